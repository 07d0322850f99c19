//! `asperity view`: a window on a scene, through the host path.
//!
//! The viewer is a host engine of asperity's own: it owns a window (winit,
//! X11), a context created with the window's surface extensions and
//! `VK_KHR_swapchain`, and a [`present::Presenter`] (swapchain, frames in
//! flight). Each frame it records asperity's draws with
//! [`crate::render::host::HostScene::record`] inside its own dynamic
//! rendering on the acquired swapchain image — the same record phase an
//! engine uses — then its overlay in a second pass. A scene the keys
//! change is planned and prepared again with
//! [`crate::render::renderer::Renderer::prepare_for_host_with`]; the old
//! one is handed to [`crate::render::host::Retired`] with the last frame
//! that recorded it and dropped once that frame's fence has been waited on.
//!
//! Threads: the window, the device's queue and every draw live on the
//! caller's thread (winit's event loop). The error measurement
//! ([`measure`]) runs on a worker thread with its own context.
//!
//! Nothing here prints: screenshots and notes reach the caller through
//! [`ViewerEvent`]s; diagnostics go to `log`.

pub mod controls;
pub mod font;
pub mod measure;
pub mod overlay;
pub mod present;
pub mod script;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use ash::vk;
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key as WinitKey, NamedKey};
use winit::window::{Window, WindowId};

use crate::error::UserFault;
use crate::gpu::{Context, ContextDesc, GpuError, ValidationReport};
use crate::render::host::{
    FrameInputs, HostDiagnostics, HostPass, HostScene, HostTarget, HostViewport, Retired,
};
use crate::render::renderer::{RenderError, Renderer};
use crate::scene::desc::{LoadedScene, SceneDesc};
use crate::shader::ShaderCompiler;
use controls::{Key, Orbit, Settings};
use present::{DEPTH_FORMAT, FRAMES_IN_FLIGHT, FrameWork, Presenter};
use script::{Button, Event, Script};

/// Why the viewer stopped.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// A bad scene, script or flag (exit code 2).
    #[error("{0}")]
    Input(String),
    /// The window system: no display, no surface, no presentable format.
    #[error("window: {0}")]
    Window(String),
    /// The device was lost in this call; the viewer stops.
    #[error("the Vulkan device was lost ({0} returned VK_ERROR_DEVICE_LOST); the viewer stops")]
    DeviceLost(&'static str),
    /// Any other Vulkan or allocation failure.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A render failure that is not the user's.
    #[error(transparent)]
    Render(RenderError),
}

impl From<RenderError> for ViewerError {
    fn from(e: RenderError) -> ViewerError {
        match e {
            RenderError::Input(s) => ViewerError::Input(s),
            RenderError::Gpu(GpuError::DeviceLost { call, .. }) => ViewerError::DeviceLost(call),
            RenderError::Gpu(g) => ViewerError::Gpu(g),
            other => ViewerError::Render(other),
        }
    }
}

impl UserFault for ViewerError {
    fn is_user_error(&self) -> bool {
        matches!(self, ViewerError::Input(_))
    }
}

/// How to run the viewer.
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// The scene file (reloaded when it changes on disk).
    pub scene: PathBuf,
    /// Scene overrides, applied first on every load (`--set`, `--technique`, `--size`).
    pub overrides: Vec<String>,
    /// Replayed input events (`--script`).
    pub script: Option<Script>,
    /// Where screenshots are written.
    pub out_dir: PathBuf,
    /// The validation layer on, its messages counted.
    pub validation: bool,
    /// A device-name filter, as `ContextDesc::adapter`.
    pub adapter: Option<String>,
    /// The shader and pipeline cache's folder ([`Renderer::with_shader_cache`]).
    pub shader_cache: Option<PathBuf>,
    /// The root of the precomputed maps' disk caches (VDM tables, cone
    /// maps; [`Renderer::with_cache_dir`]).
    pub cache_dir: Option<PathBuf>,
    /// The ground truth's disk cache (the error measurement).
    pub truth_cache: Option<PathBuf>,
}

/// What the viewer tells its caller as it runs.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewerEvent {
    /// A screenshot was written here.
    Screenshot(PathBuf),
    /// A one-line note (a skipped technique, a refused reload, a measurement).
    Note(String),
    /// `technique = "auto"` chose (at the start) or changed its choice for
    /// an object as the camera moved: `OBJECT: SETTING`.
    Auto(String),
}

/// What a finished session did.
#[derive(Clone, Debug, Default)]
pub struct ViewerSummary {
    /// Frames presented.
    pub frames: u64,
    /// Median GPU ms of the scene's draws over the last 30 frames.
    pub median_gpu_ms: Option<f64>,
    /// Times `technique = "auto"` changed an object's choice as the camera
    /// moved (0 without auto materials).
    pub auto_changes: u64,
    /// Event-loop wake-ups while the window was minimised or occluded (a
    /// loop that polls would count thousands a second; one that waits, the
    /// window system's events only).
    pub hidden_wakeups: u64,
    /// Frames presented while the window was minimised or occluded (0).
    pub hidden_frames: u64,
    /// What the validation layer said on the viewer's and the worker's contexts.
    pub validation: ValidationReport,
}

/// Runs the viewer until the window closes or the script quits.
pub fn run(
    options: ViewerOptions,
    on_event: &mut dyn FnMut(&ViewerEvent),
) -> Result<ViewerSummary, ViewerError> {
    // Refuse a bad scene before any window opens.
    let settings = Settings {
        base: options.overrides.clone(),
        ..Settings::default()
    };
    let scene = load(&options, &settings)?;
    check_screenshots(&options, &scene)?;
    std::fs::create_dir_all(&options.out_dir).map_err(|e| {
        ViewerError::Input(format!(
            "{}: cannot create the screenshot folder: {e}",
            options.out_dir.display()
        ))
    })?;
    let event_loop = EventLoop::new().map_err(|e| {
        ViewerError::Window(format!(
            "cannot open the X11 display (DISPLAY={}): {e}",
            std::env::var("DISPLAY").unwrap_or_default()
        ))
    })?;
    let display = event_loop
        .display_handle()
        .map_err(|e| ViewerError::Window(format!("display handle: {e}")))?
        .as_raw();
    let instance_extensions = ash_window::enumerate_required_extensions(display)
        .map_err(|e| {
            ViewerError::Window(format!("no Vulkan surface extension for this display: {e}"))
        })?
        .iter()
        // SAFETY: ash-window returns pointers to its static extension names.
        .map(|p| unsafe { std::ffi::CStr::from_ptr(*p) })
        .collect();
    let ctx = Context::new(&ContextDesc {
        validation: options.validation,
        adapter: options.adapter.clone(),
        instance_extensions,
        device_extensions: vec![ash::khr::swapchain::NAME],
        ..Default::default()
    })?;
    let renderer = Renderer::new(
        ctx.clone(),
        ShaderCompiler::from_env().map_err(RenderError::from)?,
    )
    .with_cache_dir(options.cache_dir.clone())
    .with_shader_cache(options.shader_cache.clone());
    let orbit = Orbit::of(&scene.desc);
    let mtime = modified(&options.scene);
    let mut app = App {
        options,
        on_event,
        ctx,
        renderer,
        settings,
        scene,
        mtime,
        last_poll: Instant::now(),
        orbit,
        moved: false,
        window: None,
        presenter: None,
        host: None,
        retired: Retired::new(),
        gpu_ms: VecDeque::new(),
        primitives: None,
        notes: VecDeque::new(),
        script_at: 0,
        waiting_size: None,
        screenshot: None,
        cursor: None,
        buttons: [false; 3],
        quit: false,
        error: None,
        frames: 0,
        overlay: None,
        show_overlay: true,
        measurer: None,
        flip_mode: false,
        waiting_error: None,
        waiting_reload: None,
        waiting_hidden: None,
        hidden_wakeups: 0,
        hidden_frames: 0,
        minimised: false,
        occluded: false,
        auto: Vec::new(),
        auto_changes: 0,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::Window(format!("event loop: {e}")))?;
    app.shutdown()
}

fn load(options: &ViewerOptions, settings: &Settings) -> Result<LoadedScene, ViewerError> {
    SceneDesc::load(
        &options.scene,
        &settings.overrides(),
        &crate::technique::Catalog,
    )
    .map_err(|e| ViewerError::Input(e.to_string()))
}

/// Refuses, before any window opens, a scripted screenshot that would
/// replace one of the scene's inputs (or is no file an output may replace).
fn check_screenshots(options: &ViewerOptions, scene: &LoadedScene) -> Result<(), ViewerError> {
    let inputs = scene.input_files();
    let events = options.script.iter().flat_map(|s| &s.events);
    for (_, event, line) in events {
        if let Event::Screenshot(name, _) = event {
            crate::io::check_output(&options.out_dir.join(name), &inputs)
                .map_err(|e| ViewerError::Input(format!("script line {line}: {e}")))?;
        }
    }
    Ok(())
}

/// The line number [`App::next_event`] gives the `quit` that ends a script
/// which ran out without one (script lines count from 1).
const SCRIPT_END_LINE: usize = 0;

fn modified(path: &std::path::Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// How long a scripted resize may take to reach the swapchain.
const RESIZE_TIMEOUT: Duration = Duration::from_secs(10);
/// The longest a script's `wait-hidden` waits.
const HIDDEN_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a scripted `wait-error` may wait.
const MEASURE_TIMEOUT: Duration = Duration::from_secs(600);
/// How long a scripted `wait-reload` may wait for the file to change.
const RELOAD_TIMEOUT: Duration = Duration::from_secs(60);
/// Frames whose GPU time the overlay's median covers.
const TIMING_WINDOW: usize = 30;
/// How often the scene file's mtime is polled.
const RELOAD_POLL: Duration = Duration::from_millis(500);

struct App<'a> {
    options: ViewerOptions,
    on_event: &'a mut dyn FnMut(&ViewerEvent),
    ctx: Context,
    renderer: Renderer,
    settings: Settings,
    /// The scene as loaded (its file's camera and size).
    scene: LoadedScene,
    mtime: Option<SystemTime>,
    last_poll: Instant,
    orbit: Orbit,
    /// The camera left the scene file's (the frame then uses `orbit`).
    moved: bool,
    window: Option<Window>,
    presenter: Option<Presenter>,
    host: Option<HostScene>,
    retired: Retired<HostScene>,
    gpu_ms: VecDeque<f64>,
    primitives: Option<u64>,
    notes: VecDeque<String>,
    script_at: usize,
    /// A scripted resize not yet in the swapchain: the size and when asked.
    waiting_size: Option<([u32; 2], Instant)>,
    screenshot: Option<(String, bool)>,
    cursor: Option<(f64, f64)>,
    buttons: [bool; 3],
    quit: bool,
    error: Option<ViewerError>,
    frames: u64,
    overlay: Option<overlay::Overlay>,
    show_overlay: bool,
    measurer: Option<measure::Measurer>,
    flip_mode: bool,
    waiting_error: Option<Instant>,
    /// A scripted `wait-reload`: since when.
    waiting_reload: Option<Instant>,
    /// A script's `wait-hidden`, since when.
    waiting_hidden: Option<Instant>,
    /// Wake-ups and frames while hidden (`ViewerSummary`).
    hidden_wakeups: u64,
    hidden_frames: u64,
    minimised: bool,
    occluded: bool,
    /// What `technique = "auto"` chose for the scene now drawn, per object.
    auto: Vec<crate::render::auto::Decision>,
    /// Times a re-choice changed an object's setting.
    auto_changes: u64,
}

/// Frames between two re-choices of `technique = "auto"` for the moving camera.
const AUTO_EVERY: u64 = 10;

impl App<'_> {
    fn note(&mut self, text: String) {
        log::info!("{text}");
        (self.on_event)(&ViewerEvent::Note(text.clone()));
        self.notes.push_back(text);
        while self.notes.len() > 3 {
            self.notes.pop_front();
        }
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: ViewerError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        event_loop.exit();
    }

    /// The scene as the current frame sees it: the camera the mouse moved
    /// and the swapchain's size.
    fn frame_desc(&self, extent: vk::Extent2D) -> SceneDesc {
        let mut d = self.scene.desc.clone();
        if self.moved {
            d.camera = self.orbit.desc();
        }
        d.image.size = [extent.width, extent.height];
        d
    }

    /// `technique = "auto"` resolved for the camera and frame the viewer
    /// shows now, keeping the current choices where they still hold
    /// (`render::auto::choose`'s hysteresis); `None` without auto materials.
    fn choose(
        &self,
        scene: &LoadedScene,
    ) -> Result<Option<crate::render::auto::Resolved>, ViewerError> {
        if !crate::render::auto::has_auto(scene) {
            return Ok(None);
        }
        let mut framed = scene.clone();
        if self.moved {
            framed.desc.camera = self.orbit.desc();
        }
        if let Some(e) = self.presenter.as_ref().and_then(Presenter::extent) {
            framed.desc.image.size = [e.width, e.height];
        }
        let current = self.auto.iter().map(|d| (d.index, d.setting)).collect();
        let mut r = crate::render::auto::resolve(&framed, &current)
            .map_err(|e| ViewerError::Input(e.to_string()))?;
        // The host plan follows the scene file's camera and size, as
        // without auto; only the choice saw the moved camera.
        r.scene.desc.camera = scene.desc.camera.clone();
        r.scene.desc.image.size = scene.desc.image.size;
        Ok(Some(r))
    }

    /// Plans and prepares the scene with the current settings.
    fn build(
        &self,
    ) -> Result<(LoadedScene, HostScene, Vec<crate::render::auto::Decision>), ViewerError> {
        let scene = load(&self.options, &self.settings)?;
        let resolved = self.choose(&scene)?;
        let presenter = self.presenter.as_ref().expect("a presenter before a build");
        let (host, _report) = self.renderer.prepare_for_host_with(
            resolved.as_ref().map_or(&scene, |r| &r.scene),
            &HostTarget::new(presenter.format(), DEPTH_FORMAT).frames_in_flight(FRAMES_IN_FLIGHT),
            HostDiagnostics {
                wireframe: self.settings.wireframe,
                flag_back_faces: self.settings.flag_back_faces,
            },
        )?;
        Ok((
            scene,
            host,
            resolved.map(|r| r.decisions).unwrap_or_default(),
        ))
    }

    /// Takes a new set of auto decisions, announcing each object's choice
    /// that is new or changed.
    fn take_auto(&mut self, decisions: Vec<crate::render::auto::Decision>) {
        for d in &decisions {
            let before = self.auto.iter().find(|x| x.index == d.index);
            if before.is_some_and(|b| b.setting == d.setting) {
                continue;
            }
            if before.is_some() {
                self.auto_changes += 1;
            }
            (self.on_event)(&ViewerEvent::Auto(format!("{}: {}", d.object, d.chosen)));
        }
        self.auto = decisions;
    }

    /// Every [`AUTO_EVERY`] frames with the camera moved: chooses again and
    /// rebuilds when a choice changed.
    fn rechoose(&mut self) -> Result<(), ViewerError> {
        if self.auto.is_empty() || self.frames % AUTO_EVERY != 0 {
            return Ok(());
        }
        let Some(r) = self.choose(&self.scene)? else {
            return Ok(());
        };
        let changed = r.decisions.iter().any(|d| {
            self.auto
                .iter()
                .find(|x| x.index == d.index)
                .is_none_or(|x| x.setting != d.setting)
        });
        if changed {
            self.rebuild("auto")?;
        }
        Ok(())
    }

    /// Swaps in a freshly built scene; a user's error is a note and the
    /// old scene stays (returns false), anything else stops the viewer.
    fn rebuild(&mut self, what: &str) -> Result<bool, ViewerError> {
        match self.build() {
            Ok((scene, host, decisions)) => {
                self.scene = scene;
                self.take_auto(decisions);
                if let Some(old) = self.host.replace(host) {
                    let next = self.presenter.as_ref().map_or(0, |p| p.next_frame());
                    self.retired.retire(next.saturating_sub(1), old);
                }
                Ok(true)
            }
            Err(e) if e.is_user_error() => {
                self.note(format!("{what}: {e}"));
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }

    fn selected(&self) -> Option<(String, &'static str)> {
        let m = self.settings.material(&self.scene.desc)?.to_string();
        let t = self
            .host
            .as_ref()?
            .plan()
            .materials
            .iter()
            .find(|pm| pm.name == m)?
            .technique;
        Some((m, t))
    }

    fn key(&mut self, key: Key) -> Result<(), ViewerError> {
        match key {
            Key::NextTechnique => {
                let Some((m, current)) = self.selected() else {
                    return Ok(());
                };
                let before = self.settings.technique.get(&m).cloned();
                let mut candidate = current;
                for _ in 0..crate::technique::REGISTRY.len() {
                    candidate = Settings::next_technique(candidate);
                    if candidate == current {
                        break;
                    }
                    self.settings
                        .technique
                        .insert(m.clone(), candidate.to_string());
                    match self.build() {
                        Ok((scene, host, decisions)) => {
                            self.scene = scene;
                            self.take_auto(decisions);
                            if let Some(old) = self.host.replace(host) {
                                let next = self.presenter.as_ref().map_or(0, |p| p.next_frame());
                                self.retired.retire(next.saturating_sub(1), old);
                            }
                            self.note(format!("{m}: {candidate}"));
                            return Ok(());
                        }
                        Err(e) if e.is_user_error() => {
                            self.note(format!("skipped {candidate}: {e}"));
                        }
                        Err(e) => return Err(e),
                    }
                }
                match before {
                    Some(t) => self.settings.technique.insert(m, t),
                    None => self.settings.technique.remove(&m),
                };
            }
            Key::NextMaterial => {
                self.settings.selected += 1;
                if let Some((m, t)) = self.selected() {
                    self.note(format!("selected {m} ({t})"));
                }
            }
            Key::Wireframe => {
                self.settings.wireframe = !self.settings.wireframe;
                if !self.rebuild("wireframe")? {
                    self.settings.wireframe = !self.settings.wireframe;
                }
            }
            Key::BackFaces => {
                self.settings.flag_back_faces = !self.settings.flag_back_faces;
                if !self.rebuild("back faces")? {
                    self.settings.flag_back_faces = !self.settings.flag_back_faces;
                }
            }
            Key::Raise | Key::Lower => {
                let Some((m, t)) = self.selected() else {
                    return Ok(());
                };
                let info = crate::technique::find(t).expect("a planned technique is registered");
                match controls::main_tunable(info) {
                    Some(k) => self.step(&m, k, key == Key::Raise)?,
                    None => self.note(format!("{t} has no layer, step, level or error tunable")),
                }
            }
            Key::Shadows | Key::DepthOffset | Key::Silhouette => {
                let Some((m, t)) = self.selected() else {
                    return Ok(());
                };
                let k = match key {
                    Key::Shadows => "shadows",
                    Key::DepthOffset => "depth_offset",
                    _ => "silhouette",
                };
                let has = crate::technique::find(t).and_then(|i| i.param(k)).is_some();
                if has {
                    self.step(&m, k, true)?;
                } else {
                    self.note(format!("{t} has no {k}"));
                }
            }
            Key::Screenshot => {
                let name = format!("screenshot-{:05}.png", self.frames);
                self.screenshot = Some((name, false));
            }
            Key::MeasureError => self.start_measure()?,
            Key::FlipMap => {
                self.flip_mode = !self.flip_mode;
                if self.flip_mode && self.overlay.as_ref().is_none_or(|o| !o.has_flip()) {
                    self.note("no measurement yet: press e first".into());
                    self.flip_mode = false;
                }
            }
            Key::ResetCamera => {
                self.orbit = Orbit::of(&self.scene.desc);
                self.moved = false;
            }
            Key::Overlay => self.show_overlay = !self.show_overlay,
            Key::Quit => self.quit = true,
        }
        Ok(())
    }

    fn step(&mut self, material: &str, key: &str, up: bool) -> Result<(), ViewerError> {
        let Some(host) = self.host.as_ref() else {
            return Ok(());
        };
        let before = self.settings.params.clone();
        match self.settings.step(host.plan(), material, key, up) {
            Some(v) => {
                if self.rebuild(key)? {
                    self.note(format!("{material}: {key} = {v}"));
                } else {
                    self.settings.params = before;
                }
            }
            None => self.note(format!("{key} cannot be stepped")),
        }
        Ok(())
    }

    fn drag(&mut self, button: Button, dx: f64, dy: f64) {
        let h = self
            .presenter
            .as_ref()
            .and_then(Presenter::extent)
            .map_or(1.0, |e| f64::from(e.height));
        match button {
            Button::Left => self.orbit.orbit(dx, dy),
            Button::Right => self.orbit.pan(dx, dy, h),
            Button::Middle => self.orbit.zoom(-dy / 40.0),
        }
        self.moved = true;
    }

    fn start_measure(&mut self) -> Result<(), ViewerError> {
        let Some(extent) = self.presenter.as_ref().and_then(Presenter::extent) else {
            self.note("no frame drawn yet to measure".into());
            return Ok(());
        };
        let mut scene = self.scene.clone();
        scene.desc = self.frame_desc(extent);
        if self.measurer.is_none() {
            self.measurer = Some(measure::Measurer::start(&self.options));
        }
        let m = self.measurer.as_mut().expect("started above");
        m.request(scene);
        self.note(format!(
            "measuring {}x{} against the truth…",
            extent.width, extent.height
        ));
        Ok(())
    }

    /// Runs the script's events due before frame `self.frames`; stops at
    /// one that must wait (a resize not yet applied, a measurement).
    fn run_script(&mut self) -> Result<(), ViewerError> {
        let file = self.options.scene.display().to_string();
        while let Some((frame, event, line)) = self.next_event() {
            if frame > self.frames {
                break;
            }
            if let Some((size, since)) = self.waiting_size {
                let now = self.presenter.as_ref().and_then(Presenter::extent);
                if now.is_some_and(|e| [e.width, e.height] == size) {
                    self.waiting_size = None;
                } else if since.elapsed() > RESIZE_TIMEOUT {
                    return Err(ViewerError::Window(format!(
                        "script line {line}: the window did not take {}x{} within {} s (it is {:?})",
                        size[0],
                        size[1],
                        RESIZE_TIMEOUT.as_secs(),
                        now.map(|e| (e.width, e.height))
                    )));
                } else {
                    break;
                }
            }
            let busy = self.measurer.as_ref().is_some_and(|m| m.busy());
            if still_waiting(&mut self.waiting_error, busy, MEASURE_TIMEOUT, line, || {
                format!("the measurement took over {} s", MEASURE_TIMEOUT.as_secs())
            })? {
                break;
            }
            let shown = !(self.minimised || self.occluded);
            if still_waiting(
                &mut self.waiting_hidden,
                shown,
                HIDDEN_TIMEOUT,
                line,
                || {
                    format!(
                        "the window was not minimised or occluded within {} s",
                        HIDDEN_TIMEOUT.as_secs()
                    )
                },
            )? {
                break;
            }
            if let Some(since) = self.waiting_reload {
                if since.elapsed() > RELOAD_TIMEOUT {
                    return Err(ViewerError::Window(format!(
                        "script line {line}: the scene file did not change within {} s",
                        RELOAD_TIMEOUT.as_secs()
                    )));
                }
                break;
            }
            if self.screenshot.is_some() {
                // One screenshot a frame: the next waits a frame.
                break;
            }
            log::debug!("{file}: script line {line}: {event:?}");
            self.script_at += 1;
            match event {
                Event::Key(k) => self.key(k)?,
                Event::Drag(b, dx, dy) => self.drag(b, dx, dy),
                Event::Scroll(lines) => {
                    self.orbit.zoom(lines);
                    self.moved = true;
                }
                Event::Resize(w, h) => {
                    if let Some(win) = &self.window {
                        let _ = win.request_inner_size(winit::dpi::PhysicalSize::new(w, h));
                    }
                    if let Some(p) = self.presenter.as_mut() {
                        p.invalidate();
                    }
                    self.waiting_size = Some(([w, h], Instant::now()));
                }
                Event::Screenshot(name, overlay) => self.screenshot = Some((name, overlay)),
                Event::WaitError => self.waiting_error = Some(Instant::now()),
                Event::WaitReload => self.waiting_reload = Some(Instant::now()),
                Event::WaitHidden => self.waiting_hidden = Some(Instant::now()),
                Event::Quit => {
                    if line == SCRIPT_END_LINE {
                        self.note("the script ran out without quit; closing the viewer".into());
                    }
                    self.quit = true;
                    break;
                }
            }
        }
        Ok(())
    }

    /// The script's next event; once it has run out without `quit`, a
    /// `quit` at its last frame ([`SCRIPT_END_LINE`]), so a script always
    /// ends the session.
    fn next_event(&self) -> Option<(u64, Event, usize)> {
        let events = &self.options.script.as_ref()?.events;
        match events.get(self.script_at) {
            Some(e) => Some(e.clone()),
            None if self.script_at == events.len() => Some((
                events.last().map_or(0, |e| e.0),
                Event::Quit,
                SCRIPT_END_LINE,
            )),
            None => None,
        }
    }

    fn poll_scene_file(&mut self) -> Result<(), ViewerError> {
        if self.last_poll.elapsed() < RELOAD_POLL {
            return Ok(());
        }
        self.last_poll = Instant::now();
        let now = modified(&self.options.scene);
        if now != self.mtime {
            self.mtime = now;
            self.waiting_reload = None;
            if self.rebuild("reload")? {
                if !self.moved {
                    self.orbit = Orbit::of(&self.scene.desc);
                }
                self.note(format!("reloaded {}", self.options.scene.display()));
            }
        }
        Ok(())
    }

    fn poll_measure(&mut self) -> Result<(), ViewerError> {
        let Some(m) = self.measurer.as_mut() else {
            return Ok(());
        };
        let Some(result) = m.poll() else {
            return Ok(());
        };
        match result {
            Ok(done) => {
                let line = done.summary();
                if let Some(o) = self.overlay.as_mut() {
                    o.set_flip(&self.ctx, &done.flip_map)?;
                    o.set_measure(line.clone());
                }
                self.note(line);
            }
            Err(e) if e.is_user_error() => self.note(format!("measure: {e}")),
            Err(e) => return Err(e),
        }
        Ok(())
    }

    fn overlay_text(&self, extent: vk::Extent2D) -> Vec<String> {
        let mut lines = Vec::new();
        if let Some(host) = &self.host {
            let selected = self.settings.material(&self.scene.desc).unwrap_or("");
            for pm in &host.plan().materials {
                let mark = if pm.name == selected { ">" } else { " " };
                let tunables = pm.tunables.describe_explicit();
                let main = crate::technique::find(pm.technique)
                    .and_then(controls::main_tunable)
                    .map(|k| format!(" {k}={}", pm.tunables.get(k)))
                    .unwrap_or_default();
                lines.push(format!(
                    "{mark}{}: {}{main}{}",
                    pm.name,
                    pm.technique,
                    if tunables.is_empty() {
                        String::new()
                    } else {
                        format!(" [{}]", tunables.join(" "))
                    }
                ));
            }
        }
        for d in &self.auto {
            lines.push(format!(
                " auto {}: {} (p99 budget {} px)",
                d.object, d.chosen, d.budget_px
            ));
        }
        let median = median(&self.gpu_ms);
        lines.push(format!(
            "{}x{}  gpu {} ms (median of {})  primitives {}",
            extent.width,
            extent.height,
            median.map_or("-".to_string(), |m| format!("{m:.2}")),
            self.gpu_ms.len(),
            self.primitives.map_or("-".to_string(), |p| p.to_string())
        ));
        let mut flags = Vec::new();
        if self.settings.wireframe {
            flags.push("wireframe");
        }
        if self.settings.flag_back_faces {
            flags.push("back faces");
        }
        if self.flip_mode {
            flags.push("FLIP map");
        }
        if !flags.is_empty() {
            lines.push(flags.join(", "));
        }
        if let Some(m) = self.overlay.as_ref().and_then(|o| o.measure()) {
            lines.push(m.to_string());
        }
        lines.extend(self.notes.iter().cloned());
        lines
    }

    fn draw(&mut self) -> Result<(), ViewerError> {
        let Some(window) = self.window.as_ref() else {
            return Ok(());
        };
        let size = window.inner_size();
        if size.width == 0 || size.height == 0 || self.occluded {
            self.minimised = true;
            return Ok(());
        }
        let window_size = [size.width, size.height];
        let extent_now = self.presenter.as_ref().and_then(Presenter::extent);
        let text = extent_now.map(|e| self.overlay_text(e)).unwrap_or_default();
        let base = self.scene.desc.clone();
        let Some(presenter) = self.presenter.as_mut() else {
            return Ok(());
        };
        let Some(host) = self.host.as_mut() else {
            return Ok(());
        };
        let background = host.plan().background;
        let frame = presenter.next_frame();
        let flip = self.flip_mode;
        let show = self.show_overlay;
        let overlay = std::cell::RefCell::new(self.overlay.take());
        let moved = self.moved;
        let orbit = self.orbit;
        let mut scene = |cmd: vk::CommandBuffer, extent: vk::Extent2D| -> Result<(), ViewerError> {
            if flip {
                if let Some(o) = overlay.borrow().as_ref() {
                    o.record_flip(cmd, extent)?;
                }
                return Ok(());
            }
            // The swapchain's size as the presenter made it for this frame.
            let mut d = base.clone();
            d.image.size = [extent.width, extent.height];
            if moved {
                d.camera = orbit.desc();
            }
            let camera = crate::scene::camera(&d);
            let inputs = FrameInputs {
                view: camera.view_matrix().as_mat4(),
                projection: camera.projection().as_mat4(),
                viewport: HostViewport {
                    x: 0.0,
                    y: 0.0,
                    width: extent.width as f32,
                    height: extent.height as f32,
                },
                frame,
                pass: HostPass::Dynamic,
            };
            // SAFETY: `cmd` is recording inside the presenter's scene pass,
            // whose attachments have the host target's formats; the slot
            // `frame % FRAMES_IN_FLIGHT` was waited on by the presenter.
            unsafe { host.record(cmd, &inputs) }?;
            Ok(())
        };
        let mut draw_overlay =
            |cmd: vk::CommandBuffer, _extent: vk::Extent2D| -> Result<(), ViewerError> {
                if let (true, Some(o)) = (show, overlay.borrow_mut().as_mut()) {
                    o.record_text(cmd, frame, &text)?;
                }
                Ok(())
            };
        let shot = self.screenshot.take();
        let result = presenter.frame(
            window_size,
            FrameWork {
                clear: background.map(|c| c as f32),
                scene: &mut scene,
                overlay: &mut draw_overlay,
                screenshot: shot.clone(),
            },
        );
        self.overlay = overlay.into_inner();
        let result = result?;
        match result {
            None => {
                // Minimised: the screenshot waits for a frame that draws.
                self.screenshot = shot;
                self.minimised = true;
            }
            Some((_, done)) => {
                if self.occluded {
                    self.hidden_frames += 1;
                }
                self.minimised = false;
                self.frames += 1;
                if let Some(r) = done {
                    self.finished(r)?;
                }
            }
        }
        Ok(())
    }

    fn finished(&mut self, r: present::FrameResult) -> Result<(), ViewerError> {
        self.retired.collect(r.frame);
        self.gpu_ms.push_back(r.gpu_ms);
        while self.gpu_ms.len() > TIMING_WINDOW {
            self.gpu_ms.pop_front();
        }
        if r.primitives.is_some() {
            self.primitives = r.primitives;
        }
        if let Some((name, image)) = r.screenshot {
            let path = self.options.out_dir.join(name);
            crate::io::check_output(&path, &self.scene.input_files())
                .map_err(|e| ViewerError::Input(e.to_string()))?;
            crate::io::write_png_atomic(&path, &image)
                .map_err(|e| ViewerError::Input(e.to_string()))?;
            (self.on_event)(&ViewerEvent::Screenshot(path));
        }
        Ok(())
    }

    fn tick(&mut self, event_loop: &ActiveEventLoop) -> Result<(), ViewerError> {
        if self.minimised || self.occluded {
            self.hidden_wakeups += 1;
        }
        self.poll_scene_file()?;
        self.poll_measure()?;
        self.run_script()?;
        self.rechoose()?;
        if self.quit {
            event_loop.exit();
            return Ok(());
        }
        self.draw()?;
        event_loop.set_control_flow(if self.minimised {
            // Nothing to draw: sleep until the window system wakes us.
            ControlFlow::Wait
        } else {
            ControlFlow::Poll
        });
        Ok(())
    }

    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<(), ViewerError> {
        let [w, h] = self.scene.desc.image.size;
        let window = event_loop
            .create_window(
                Window::default_attributes()
                    .with_title(format!("asperity view {}", self.options.scene.display()))
                    .with_inner_size(winit::dpi::PhysicalSize::new(w, h)),
            )
            .map_err(|e| ViewerError::Window(format!("cannot create the window: {e}")))?;
        let display = window
            .display_handle()
            .map_err(|e| ViewerError::Window(e.to_string()))?
            .as_raw();
        let handle = window
            .window_handle()
            .map_err(|e| ViewerError::Window(e.to_string()))?
            .as_raw();
        let shared = &self.ctx.shared;
        // SAFETY: the handles belong to a live window that outlives the
        // surface (the presenter, which destroys it, is dropped first).
        let surface = unsafe {
            ash_window::create_surface(&shared._entry, &shared.instance, display, handle, None)
        }
        .map_err(|e| ViewerError::Window(format!("vkCreate*SurfaceKHR: {e}")))?;
        self.presenter = Some(Presenter::new(&self.ctx, surface)?);
        self.window = Some(window);
        self.overlay = Some(overlay::Overlay::new(
            &self.ctx,
            self.renderer.shaders(),
            self.presenter.as_ref().expect("just made").format(),
        )?);
        let (scene, host, decisions) = self.build()?;
        self.scene = scene;
        self.take_auto(decisions);
        self.host = Some(host);
        Ok(())
    }

    fn shutdown(mut self) -> Result<ViewerSummary, ViewerError> {
        let finished = match self.presenter.as_mut() {
            Some(p) => p.finish(),
            None => Ok(Vec::new()),
        };
        let mut first_error = self.error.take();
        match finished {
            Ok(results) => {
                for r in results {
                    if let Err(e) = self.finished(r) {
                        first_error.get_or_insert(e);
                    }
                }
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
        let worker_validation = self.measurer.take().map(measure::Measurer::stop);
        self.retired.collect(u64::MAX);
        self.host = None;
        self.overlay = None;
        self.presenter = None;
        self.window = None;
        let mut validation = self.ctx.validation_report();
        if let Some(Some(v)) = worker_validation {
            validation.errors += v.errors;
            validation.warnings += v.warnings;
            validation.messages.extend(v.messages);
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        Ok(ViewerSummary {
            frames: self.frames,
            median_gpu_ms: median(&self.gpu_ms),
            auto_changes: self.auto_changes,
            hidden_wakeups: self.hidden_wakeups,
            hidden_frames: self.hidden_frames,
            validation,
        })
    }
}

/// A scripted wait started at `*since`: `Ok(true)` while `pending` holds
/// within `timeout` (the script stops for this frame), an error naming the
/// script line once it is over, and `Ok(false)` (the wait cleared) once
/// `pending` no longer holds.
fn still_waiting(
    since: &mut Option<Instant>,
    pending: bool,
    timeout: Duration,
    line: usize,
    what: impl FnOnce() -> String,
) -> Result<bool, ViewerError> {
    let Some(start) = *since else {
        return Ok(false);
    };
    if !pending {
        *since = None;
        return Ok(false);
    }
    if start.elapsed() > timeout {
        return Err(ViewerError::Window(format!(
            "script line {line}: {}",
            what()
        )));
    }
    Ok(true)
}

fn median(v: &VecDeque<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f64> = v.iter().copied().collect();
    s.sort_by(f64::total_cmp);
    Some(s[s.len() / 2])
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none() {
            if let Err(e) = self.open(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let result = match event {
            WindowEvent::CloseRequested => {
                self.quit = true;
                event_loop.exit();
                Ok(())
            }
            WindowEvent::Resized(size) => {
                self.minimised = size.width == 0 || size.height == 0;
                if let Some(p) = self.presenter.as_mut() {
                    p.invalidate();
                }
                Ok(())
            }
            WindowEvent::Occluded(hidden) => {
                // Minimised or fully covered (where the window system says
                // so): nothing to draw until it shows again.
                self.occluded = hidden;
                if let (false, Some(p)) = (hidden, self.presenter.as_mut()) {
                    p.invalidate();
                }
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let key = match &event.logical_key {
                    WinitKey::Named(NamedKey::Escape) => Some(Key::Quit),
                    WinitKey::Character(c) => controls::key_of_char(c),
                    _ => None,
                };
                match key {
                    Some(k) => self.key(k),
                    None => Ok(()),
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let i = match button {
                    MouseButton::Left => Some(0),
                    MouseButton::Right => Some(1),
                    MouseButton::Middle => Some(2),
                    _ => None,
                };
                if let Some(i) = i {
                    self.buttons[i] = state == ElementState::Pressed;
                }
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((px, py)) = self.cursor {
                    let (dx, dy) = (x - px, y - py);
                    for (i, b) in [Button::Left, Button::Right, Button::Middle]
                        .into_iter()
                        .enumerate()
                    {
                        if self.buttons[i] {
                            self.drag(b, dx, dy);
                        }
                    }
                }
                self.cursor = Some((x, y));
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => f64::from(y),
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.orbit.zoom(lines);
                self.moved = true;
                Ok(())
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.tick(event_loop) {
            self.fail(event_loop, e);
        }
    }
}
