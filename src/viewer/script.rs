//! `--script FILE`: timed input events, one a line, so CI can drive the
//! viewer without a person. A line is `FRAME EVENT ARGS…`: the event runs
//! before frame `FRAME` (0-based, counted in presented frames) is drawn;
//! frames never decrease down the file. `#` starts a comment. Events enter
//! where the window's own events do (the same handlers), so a scripted
//! drag orbits exactly as a mouse drag of that many pixels would.
//!
//! | event | arguments | what it does |
//! |---|---|---|
//! | `key NAME` | a key name of [`crate::viewer::controls::KEYS`] | that key pressed |
//! | `drag BUTTON DX DY` | `left` (orbit), `right` (pan) or `middle` (zoom); pixels | a mouse drag |
//! | `scroll LINES` | lines, + towards the scene | the wheel |
//! | `resize W H` | pixels | asks the window for that inner size; later events wait until the swapchain has it |
//! | `screenshot NAME.png [overlay]` | a file name, written in the viewer's output folder | the next frame's scene, before the overlay (with `overlay`: after it) |
//! | `wait-error` | none | waits until the error measurement asked for (key `e`) is shown |
//! | `wait-reload` | none | waits until the scene file changes on disk and the viewer has tried to reload it |
//! | `wait-hidden` | none | waits until the window system reports the window minimised (no area) or occluded; later events wait for frames, which resume when it shows again |
//! | `quit` | none | closes the viewer (exit 0) |
//!
//! A script that runs out without `quit` (an empty one too) closes the
//! viewer after its last event, as a `quit` there would, and says so.
//! A `screenshot` that would replace one of the scene's files is refused
//! before the window opens.

use std::path::Path;

use crate::viewer::ViewerError;
use crate::viewer::controls::{KEYS, Key};

/// A mouse button of a drag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Button {
    /// Orbit about the target.
    Left,
    /// Pan the target across the view.
    Right,
    /// Zoom (vertical motion).
    Middle,
}

/// One scripted input event.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A key press.
    Key(Key),
    /// A drag by `(dx, dy)` pixels with `button` held.
    Drag(Button, f64, f64),
    /// Wheel lines (+ zooms in).
    Scroll(f64),
    /// A window size request.
    Resize(u32, u32),
    /// A screenshot of the next frame into the output folder (with the
    /// overlay when `true`).
    Screenshot(String, bool),
    /// Wait for the pending error measurement.
    WaitError,
    /// Wait for the scene file to change and be reloaded (or refused).
    WaitReload,
    /// Wait for the window to be minimised or occluded.
    WaitHidden,
    /// Close the viewer.
    Quit,
}

/// A parsed script: events with the frame they run before, in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Script {
    /// `(frame, event, line)`, frames non-decreasing.
    pub events: Vec<(u64, Event, usize)>,
}

impl Script {
    /// Reads and parses `path`; a bad line is refused naming `file:line`.
    pub fn load(path: &Path) -> Result<Script, ViewerError> {
        let text = crate::io::read_input_text(path, 1 << 20)
            .map_err(|e| ViewerError::Input(e.to_string()))?;
        Script::parse(&path.display().to_string(), &text)
    }

    /// Parses script `text`; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Script, ViewerError> {
        let mut events = Vec::new();
        let mut last = 0u64;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let bad = |why: String| ViewerError::Input(format!("{file}:{line}: {why}"));
            let words: Vec<&str> = content.split_whitespace().collect();
            let frame: u64 = words[0].parse().map_err(|_| {
                bad(format!(
                    "'{}': expected a frame number first (FRAME EVENT ARGS…)",
                    words[0]
                ))
            })?;
            if frame < last {
                return Err(bad(format!(
                    "frame {frame} comes after frame {last}: frames never decrease"
                )));
            }
            last = frame;
            let Some(&name) = words.get(1) else {
                return Err(bad(format!(
                    "frame {frame} has no event; expected one of: {}",
                    EVENT_NAMES
                )));
            };
            let args = &words[2..];
            let arity = |n: usize, usage: &str| {
                if args.len() == n {
                    Ok(())
                } else {
                    Err(bad(format!(
                        "'{name}' takes {n} argument(s): {name} {usage}"
                    )))
                }
            };
            let number = |s: &str, what: &str| -> Result<f64, ViewerError> {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("'{s}': {what} must be a finite number")))
            };
            let event = match name {
                "key" => {
                    arity(1, "NAME")?;
                    let key = KEYS.iter().find(|(n, _, _)| *n == args[0]).ok_or_else(|| {
                        bad(format!(
                            "unknown key '{}'; allowed: {}",
                            args[0],
                            KEYS.iter()
                                .map(|(n, _, _)| *n)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ))
                    })?;
                    Event::Key(key.1)
                }
                "drag" => {
                    arity(3, "left|right|middle DX DY")?;
                    let button = match args[0] {
                        "left" => Button::Left,
                        "right" => Button::Right,
                        "middle" => Button::Middle,
                        other => {
                            return Err(bad(format!(
                                "unknown button '{other}'; allowed: left, right, middle"
                            )));
                        }
                    };
                    Event::Drag(button, number(args[1], "DX")?, number(args[2], "DY")?)
                }
                "scroll" => {
                    arity(1, "LINES")?;
                    Event::Scroll(number(args[0], "LINES")?)
                }
                "resize" => {
                    arity(2, "W H")?;
                    let side = |s: &str| {
                        s.parse::<u32>()
                            .ok()
                            .filter(|v| (16..=8192).contains(v))
                            .ok_or_else(|| bad(format!("'{s}': a side must be 16..=8192 pixels")))
                    };
                    Event::Resize(side(args[0])?, side(args[1])?)
                }
                "screenshot" => {
                    let with_overlay = args.len() == 2 && args[1] == "overlay";
                    if !with_overlay {
                        arity(1, "NAME.png [overlay]")?;
                    }
                    let n = args[0];
                    let plain = Path::new(n)
                        .file_name()
                        .is_some_and(|f| f == std::ffi::OsStr::new(n));
                    if !plain || !n.ends_with(".png") {
                        return Err(bad(format!(
                            "'{n}': a screenshot is a plain file name ending in .png (written in the output folder)"
                        )));
                    }
                    Event::Screenshot(n.to_string(), with_overlay)
                }
                "wait-error" => {
                    arity(0, "")?;
                    Event::WaitError
                }
                "wait-reload" => {
                    arity(0, "")?;
                    Event::WaitReload
                }
                "wait-hidden" => {
                    arity(0, "")?;
                    Event::WaitHidden
                }
                "quit" => {
                    arity(0, "")?;
                    Event::Quit
                }
                other => {
                    return Err(bad(format!(
                        "unknown event '{other}'; expected one of: {EVENT_NAMES}"
                    )));
                }
            };
            events.push((frame, event, line));
        }
        Ok(Script { events })
    }
}

const EVENT_NAMES: &str =
    "key, drag, scroll, resize, screenshot, wait-error, wait-reload, wait-hidden, quit";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_script_parses_every_event_in_order() {
        let s = Script::parse(
            "s.txt",
            "# start\n0 key t\n2 drag left 30 -4.5\n2 scroll 1\n5 resize 200 100 # smaller\n6 screenshot a.png\n7 wait-error\n8 screenshot b.png overlay\n9 quit\n",
        )
        .unwrap();
        assert_eq!(s.events.len(), 8);
        assert_eq!(s.events[0], (0, Event::Key(Key::NextTechnique), 2));
        assert_eq!(s.events[1], (2, Event::Drag(Button::Left, 30.0, -4.5), 3));
        assert_eq!(s.events[3], (5, Event::Resize(200, 100), 5));
        assert_eq!(
            s.events[4],
            (6, Event::Screenshot("a.png".into(), false), 6)
        );
        assert_eq!(s.events[6], (8, Event::Screenshot("b.png".into(), true), 8));
        assert_eq!(s.events[7], (9, Event::Quit, 9));
    }

    #[test]
    fn a_bad_line_is_refused_naming_file_and_line() {
        let cases = [
            ("0 key t\n1 jump\n", "s.txt:2: unknown event 'jump'"),
            ("3 key t\n1 quit\n", "s.txt:2: frame 1 comes after frame 3"),
            ("x key t\n", "s.txt:1: 'x': expected a frame number"),
            ("0 key zz\n", "s.txt:1: unknown key 'zz'; allowed: t,"),
            ("0 drag up 1 2\n", "s.txt:1: unknown button 'up'"),
            ("0 resize 8 100\n", "s.txt:1: '8': a side must be 16..=8192"),
            (
                "0 screenshot ../a.png\n",
                "s.txt:1: '../a.png': a screenshot is a plain file name",
            ),
            ("0 quit now\n", "s.txt:1: 'quit' takes 0 argument(s)"),
            (
                "0 screenshot a.png b\n",
                "s.txt:1: 'screenshot' takes 1 argument(s)",
            ),
        ];
        for (text, want) in cases {
            let e = Script::parse("s.txt", text).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}: {e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
    }
}
