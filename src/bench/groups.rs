//! The rows by scene view (each view is one frontier, one plot, one row of
//! `frontier.md`) and each view's frontier rows: what the report draws and
//! the claims check, shared by both.

use super::config::{elevation_label, num};
use super::frontier::{Point, frontier};
use super::record::Row;
use std::collections::BTreeMap;

/// A scene view: the rows one frontier is drawn over.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct GroupKey {
    /// Scene name.
    pub scene: String,
    /// Elevation key segment from [`elevation_label`] (`e30`, `e-scene`).
    pub elevation: String,
    /// Frame size as `WxH`, pixels.
    pub size: String,
    /// The other axes off their defaults, comma-separated (`height scale x2`, `shadows on`); empty
    /// at defaults.
    pub rest: String,
}

impl GroupKey {
    /// The view `r` was measured at.
    pub fn of(r: &Row) -> GroupKey {
        let mut rest = Vec::new();
        if r.height_scale_factor != 1.0 {
            rest.push(format!("height scale x{}", num(r.height_scale_factor)));
        }
        if r.shadows {
            rest.push("shadows on".to_string());
        }
        GroupKey {
            scene: r.scene.clone(),
            elevation: elevation_label(r.elevation_deg),
            size: format!("{}x{}", r.width, r.height),
            rest: rest.join(", "),
        }
    }

    /// Human-readable view for headings and plot titles, e.g. `bricks, elevation 30 deg, 512x512,
    /// shadows on`.
    pub fn label(&self) -> String {
        let elev = match self.elevation.strip_prefix('e') {
            Some("-scene") => "scene view".to_string(),
            Some(e) => format!("elevation {e} deg"),
            None => self.elevation.clone(),
        };
        let mut s = format!("{}, {elev}, {}", self.scene, self.size);
        if !self.rest.is_empty() {
            s.push_str(", ");
            s.push_str(&self.rest);
        }
        s
    }

    /// The view as a file name: alphanumerics, `-`, `_` and `.` only.
    pub(super) fn file_stem(&self) -> String {
        let raw = format!(
            "{}__{}__{}__{}",
            self.scene, self.elevation, self.size, self.rest
        );
        raw.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                    c
                } else {
                    '-'
                }
            })
            .collect::<String>()
            .trim_end_matches(['_', '-'])
            .to_string()
    }
}

/// The main study's rows by scene view, leaving out rows with nothing
/// compared (their figures rank nothing).
pub fn groups(rows: &[Row]) -> BTreeMap<GroupKey, Vec<&Row>> {
    let mut g: BTreeMap<GroupKey, Vec<&Row>> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.study == "main" && !r.nothing_compared())
    {
        g.entry(GroupKey::of(r)).or_default().push(r);
    }
    g
}

/// The frontier rows of one group, by increasing cost.
pub fn frontier_rows<'a>(rows: &[&'a Row]) -> Vec<&'a Row> {
    let pts: Vec<Point> = rows
        .iter()
        .enumerate()
        .map(|(index, r)| Point {
            cost: r.gpu_ms,
            error: r.error.unwrap_or(f64::NAN),
            index,
        })
        .collect();
    frontier(&pts).into_iter().map(|i| rows[i]).collect()
}
