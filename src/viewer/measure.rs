//! The error measurement, off the render thread: a worker thread with its
//! own context and renderer runs [`crate::accuracy::measure`] (an offscreen
//! render of the frame's scene and camera with the analysis targets, the
//! CPU truth, every metric) and sends back the figures and the FLIP map.
//! The viewer keeps drawing meanwhile; the worker's device is its own, so
//! nothing is shared with the window's queue.

use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;

use crate::accuracy::{AccuracyOptions, AccuracyReport, measure};
use crate::gpu::{Context, ContextDesc, ValidationReport};
use crate::reference::truth::TruthOptions;
use crate::render::renderer::Renderer;
use crate::scene::desc::LoadedScene;
use crate::shader::ShaderCompiler;
use crate::viewer::{ViewerError, ViewerOptions};

/// One measurement's result.
pub struct Measured {
    /// Every figure `asperity accuracy` reports.
    pub report: AccuracyReport,
    /// The FLIP map of the render against the truth (sRGB8).
    pub flip_map: image::RgbaImage,
}

fn figure(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

impl Measured {
    /// The overlay's line.
    pub fn summary(&self) -> String {
        let r = &self.report;
        format!(
            "vs truth {}x{}: uv p99 {} texels {} px, hit/miss {:.2}%, FLIP mean {:.4}",
            r.width,
            r.height,
            figure(r.uv_error_texels.p99),
            figure(r.uv_error_pixels.p99),
            100.0 * r.hit_miss_disagreement,
            r.flip.mean
        )
    }
}

/// The worker and its channels.
pub struct Measurer {
    requests: Option<Sender<LoadedScene>>,
    results: Receiver<Result<Measured, ViewerError>>,
    pending: usize,
    worker: Option<JoinHandle<Option<ValidationReport>>>,
}

fn worker_renderer(options: &ViewerOptions) -> Result<Renderer, ViewerError> {
    let ctx = Context::new(&ContextDesc {
        validation: options.validation,
        adapter: options.adapter.clone(),
        ..Default::default()
    })?;
    let shaders = ShaderCompiler::from_env()
        .map_err(|e| ViewerError::Render(crate::render::renderer::RenderError::from(e)))?;
    Ok(Renderer::new(ctx, shaders)
        .with_cache_dir(options.cache_dir.clone())
        .with_shader_cache(options.shader_cache.clone()))
}

fn measure_one(
    renderer: &Renderer,
    scene: &LoadedScene,
    options: &AccuracyOptions,
) -> Result<Measured, ViewerError> {
    let acc = measure(renderer, scene, options)?;
    let flip = crate::metrics::compare(&acc.truth.color, &acc.render.color, None)
        .map_err(|e| ViewerError::Window(format!("FLIP map: {e}")))?;
    Ok(Measured {
        report: acc.report,
        flip_map: flip.flip_map,
    })
}

impl Measurer {
    /// Starts the worker (its context is created on the worker thread).
    pub fn start(options: &ViewerOptions) -> Measurer {
        let (requests, inbox) = channel::<LoadedScene>();
        let (outbox, results) = channel();
        let options = options.clone();
        let worker = std::thread::Builder::new()
            .name("asperity-measure".into())
            .spawn(move || {
                let renderer = worker_renderer(&options);
                let accuracy = AccuracyOptions {
                    truth: TruthOptions {
                        cache_dir: options.truth_cache.clone(),
                        ..TruthOptions::default()
                    },
                    timed_frames: 0,
                };
                for scene in inbox {
                    let result = match &renderer {
                        Ok(r) => measure_one(r, &scene, &accuracy),
                        Err(e) => Err(ViewerError::Window(format!(
                            "the measurement's device: {e}"
                        ))),
                    };
                    if outbox.send(result).is_err() {
                        break;
                    }
                }
                renderer.ok().map(|r| r.context().validation_report())
            })
            .ok();
        Measurer {
            requests: Some(requests),
            results,
            pending: 0,
            worker,
        }
    }

    /// Asks for a measurement of `scene` (its camera and size are the frame's).
    pub fn request(&mut self, scene: LoadedScene) {
        if let Some(tx) = &self.requests {
            if tx.send(scene).is_ok() {
                self.pending += 1;
            }
        }
    }

    /// A measurement is under way.
    pub fn busy(&self) -> bool {
        self.pending > 0
    }

    /// The next finished measurement, if any (never blocks).
    pub fn poll(&mut self) -> Option<Result<Measured, ViewerError>> {
        match self.results.try_recv() {
            Ok(r) => {
                self.pending = self.pending.saturating_sub(1);
                Some(r)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                if self.pending > 0 {
                    self.pending = 0;
                    Some(Err(ViewerError::Window(
                        "the measurement worker stopped".into(),
                    )))
                } else {
                    None
                }
            }
        }
    }

    /// Stops the worker (after its current measurement) and returns what
    /// the validation layer said on its context.
    pub fn stop(mut self) -> Option<ValidationReport> {
        self.requests = None;
        self.worker.take().and_then(|w| w.join().ok()).flatten()
    }
}
