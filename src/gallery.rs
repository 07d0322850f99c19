//! The demo gallery: every registered technique on every scene, one PNG each
//! (`<scene>__<technique>.png`), plus a contact sheet with the techniques as
//! columns and the scenes as rows, labelled with a built-in 5x7 bitmap font.
//!
//! The stored test references (`tests/references/`) are the same images at
//! 256x256, made by [`render_technique`].

use crate::error::UserFault;
use crate::io::{OutputError, write_png_atomic};
use crate::render::renderer::{RenderError, RenderOptions, Renderer};
use crate::scene::desc::{SceneDesc, SceneError};
use image::{Rgba, RgbaImage};
use std::path::{Path, PathBuf};

/// Why a gallery could not be made.
#[derive(Debug, thiserror::Error)]
pub enum GalleryError {
    /// The scene list was empty (no paths given and no `*.toml` in the folder).
    #[error("no scenes given (and none found)")]
    NoScenes,
    /// The scene folder could not be listed.
    #[error("{dir}: cannot list scenes: {source}")]
    List {
        /// The folder being listed.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A scene failed to parse; checked for every scene before any rendering.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// Rendering one scene with one technique failed.
    #[error("{scene} with {technique}: {source}")]
    Render {
        /// The scene's name (its file stem).
        scene: String,
        /// The technique every material was set to.
        technique: &'static str,
        /// What the renderer reported.
        source: RenderError,
    },
    /// Writing a PNG failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A bad scene or input file.
impl UserFault for GalleryError {
    fn is_user_error(&self) -> bool {
        match self {
            GalleryError::NoScenes | GalleryError::Scene(_) | GalleryError::List { .. } => true,
            GalleryError::Render { source, .. } => source.is_user_error(),
            GalleryError::Output(_) => false,
        }
    }
}

/// One rendered image of the gallery.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GalleryEntry {
    /// The scene's name (its file stem), the sheet row.
    pub scene: String,
    /// The technique every material was drawn with, the sheet column.
    pub technique: &'static str,
    /// The PNG written, `out_dir/<scene>__<technique>.png`.
    pub path: PathBuf,
}

/// What a gallery run wrote.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GalleryReport {
    /// Row order of the contact sheet.
    pub scenes: Vec<String>,
    /// Column order of the contact sheet (registry order).
    pub techniques: Vec<&'static str>,
    /// Every image written, scene by scene, each in registry order.
    pub entries: Vec<GalleryEntry>,
    /// The contact sheet, `out_dir/contact-sheet.png`.
    pub contact_sheet: PathBuf,
}

/// Every `*.toml` in `dir`, sorted by name.
pub fn scenes_in(dir: &Path) -> Result<Vec<PathBuf>, GalleryError> {
    let list = |source| GalleryError::List {
        dir: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(list)? {
        let path = entry.map_err(list)?.path();
        if path.extension().is_some_and(|e| e == "toml") && path.is_file() {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

/// A scene's name in file names and labels: its file stem.
pub fn scene_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into())
}

/// Renders the scene at `path` with every material set to `technique`
/// (plus any further `--set` style overrides).
pub fn render_technique(
    renderer: &Renderer,
    path: &Path,
    technique: &'static str,
    overrides: &[String],
) -> Result<RgbaImage, GalleryError> {
    let mut all = vec![format!("technique=\"{technique}\"")];
    all.extend(overrides.iter().cloned());
    let scene = SceneDesc::load(path, &all, &crate::technique::Catalog)?;
    let out = renderer
        .render(&scene, &RenderOptions::default())
        .map_err(|source| GalleryError::Render {
            scene: scene_name(path),
            technique,
            source,
        })?;
    Ok(out.color)
}

/// Renders every registered technique on every scene into
/// `out_dir/<scene>__<technique>.png`, then `out_dir/contact-sheet.png`.
/// Scenes are parsed first, so a bad scene stops before any rendering.
pub fn render_gallery(
    renderer: &Renderer,
    scenes: &[PathBuf],
    out_dir: &Path,
) -> Result<GalleryReport, GalleryError> {
    if scenes.is_empty() {
        return Err(GalleryError::NoScenes);
    }
    for path in scenes {
        SceneDesc::load(path, &[], &crate::technique::Catalog)?;
    }
    let techniques = crate::technique::names();
    let mut entries = Vec::new();
    let mut rows = Vec::new();
    for path in scenes {
        let scene = scene_name(path);
        let mut row = Vec::new();
        for &technique in &techniques {
            let image = render_technique(renderer, path, technique, &[])?;
            let file = out_dir.join(format!("{scene}__{technique}.png"));
            write_png_atomic(&file, &image)?;
            entries.push(GalleryEntry {
                scene: scene.clone(),
                technique,
                path: file,
            });
            row.push(image);
        }
        rows.push(row);
    }
    let names: Vec<String> = scenes.iter().map(|p| scene_name(p)).collect();
    let sheet = contact_sheet(&names, &techniques, &rows);
    let contact = out_dir.join("contact-sheet.png");
    write_png_atomic(&contact, &sheet)?;
    Ok(GalleryReport {
        scenes: names,
        techniques,
        entries,
        contact_sheet: contact,
    })
}

const SHEET_BACKGROUND: Rgba<u8> = Rgba([24, 24, 28, 255]);
const SHEET_TEXT: Rgba<u8> = Rgba([232, 232, 232, 255]);
/// Font pixels per glyph pixel on the sheet.
const LABEL_SCALE: u32 = 2;
const GAP: u32 = 8;

/// A grid of `tiles[row][column]` with `columns` as headers above and `rows`
/// as labels on the left. Cells take the largest tile's size; smaller tiles
/// are centred in theirs.
pub fn contact_sheet(rows: &[String], columns: &[&str], tiles: &[Vec<RgbaImage>]) -> RgbaImage {
    let cell_w = tiles.iter().flatten().map(|t| t.width()).max().unwrap_or(1);
    let cell_h = tiles
        .iter()
        .flatten()
        .map(|t| t.height())
        .max()
        .unwrap_or(1);
    let label_w = rows
        .iter()
        .map(|r| font::text_width(r, LABEL_SCALE))
        .max()
        .unwrap_or(0)
        + 2 * GAP;
    let header_h = font::GLYPH_H * LABEL_SCALE + 2 * GAP;
    let ncols = columns.len() as u32;
    let nrows = rows.len() as u32;
    let width = label_w + ncols * (cell_w + GAP) + GAP;
    let height = header_h + nrows * (cell_h + GAP) + GAP;
    let mut sheet = RgbaImage::from_pixel(width, height, SHEET_BACKGROUND);
    let cell_x = |c: u32| label_w + c * (cell_w + GAP);
    let cell_y = |r: u32| header_h + r * (cell_h + GAP);
    for (c, name) in columns.iter().enumerate() {
        let w = font::text_width(name, LABEL_SCALE);
        let x = cell_x(c as u32) + cell_w.saturating_sub(w) / 2;
        font::draw_text(&mut sheet, x, GAP, name, LABEL_SCALE, SHEET_TEXT);
    }
    for (r, name) in rows.iter().enumerate() {
        let y = cell_y(r as u32) + (cell_h.saturating_sub(font::GLYPH_H * LABEL_SCALE)) / 2;
        font::draw_text(&mut sheet, GAP, y, name, LABEL_SCALE, SHEET_TEXT);
    }
    for (r, row) in tiles.iter().enumerate() {
        for (c, tile) in row.iter().enumerate() {
            let x = cell_x(c as u32) + (cell_w - tile.width()) / 2;
            let y = cell_y(r as u32) + (cell_h - tile.height()) / 2;
            image::imageops::replace(&mut sheet, tile, x.into(), y.into());
        }
    }
    sheet
}

/// A 5x7 bitmap font for labels: a-z (upper case drawn as lower), 0-9, '-',
/// '_', '.' and space; anything else is drawn as a hollow box.
pub mod font {
    use image::{Rgba, RgbaImage};

    /// Glyph width in pixels (unscaled).
    pub const GLYPH_W: u32 = 5;
    /// Glyph height in pixels (unscaled).
    pub const GLYPH_H: u32 = 7;
    /// Horizontal advance in glyph pixels (one blank column between glyphs).
    pub const ADVANCE: u32 = GLYPH_W + 1;

    /// Rows top to bottom; bit 4 is the leftmost column.
    pub fn glyph(c: char) -> [u8; 7] {
        let rows: [&str; 7] = match c.to_ascii_lowercase() {
            'a' => [
                ".....", ".....", ".###.", "....#", ".####", "#...#", ".####",
            ],
            'b' => [
                "#....", "#....", "#.##.", "##..#", "#...#", "#...#", "####.",
            ],
            'c' => [
                ".....", ".....", ".###.", "#....", "#....", "#...#", ".###.",
            ],
            'd' => [
                "....#", "....#", ".##.#", "#..##", "#...#", "#...#", ".####",
            ],
            'e' => [
                ".....", ".....", ".###.", "#...#", "#####", "#....", ".###.",
            ],
            'f' => [
                "..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#...",
            ],
            'g' => [
                ".....", ".....", ".####", "#...#", ".####", "....#", ".###.",
            ],
            'h' => [
                "#....", "#....", "#.##.", "##..#", "#...#", "#...#", "#...#",
            ],
            'i' => [
                "..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###.",
            ],
            'j' => [
                "...#.", ".....", "..##.", "...#.", "...#.", "#..#.", ".##..",
            ],
            'k' => [
                "#....", "#....", "#..#.", "#.#..", "##...", "#.#..", "#..#.",
            ],
            'l' => [
                ".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###.",
            ],
            'm' => [
                ".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#",
            ],
            'n' => [
                ".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#",
            ],
            'o' => [
                ".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###.",
            ],
            'p' => [
                ".....", ".....", "####.", "#...#", "####.", "#....", "#....",
            ],
            'q' => [
                ".....", ".....", ".####", "#...#", ".####", "....#", "....#",
            ],
            'r' => [
                ".....", ".....", "#.##.", "##..#", "#....", "#....", "#....",
            ],
            's' => [
                ".....", ".....", ".####", "#....", ".###.", "....#", "####.",
            ],
            't' => [
                ".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##.",
            ],
            'u' => [
                ".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#",
            ],
            'v' => [
                ".....", ".....", "#...#", "#...#", "#...#", ".#.#.", "..#..",
            ],
            'w' => [
                ".....", ".....", "#...#", "#...#", "#.#.#", "#.#.#", ".#.#.",
            ],
            'x' => [
                ".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#",
            ],
            'y' => [
                ".....", ".....", "#...#", "#...#", ".####", "....#", ".###.",
            ],
            'z' => [
                ".....", ".....", "#####", "...#.", "..#..", ".#...", "#####",
            ],
            '0' => [
                ".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###.",
            ],
            '1' => [
                "..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###.",
            ],
            '2' => [
                ".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####",
            ],
            '3' => [
                "#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###.",
            ],
            '4' => [
                "...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#.",
            ],
            '5' => [
                "#####", "#....", "####.", "....#", "....#", "#...#", ".###.",
            ],
            '6' => [
                "..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###.",
            ],
            '7' => [
                "#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#...",
            ],
            '8' => [
                ".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###.",
            ],
            '9' => [
                ".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##..",
            ],
            '-' => [
                ".....", ".....", ".....", "#####", ".....", ".....", ".....",
            ],
            '_' => [
                ".....", ".....", ".....", ".....", ".....", ".....", "#####",
            ],
            '.' => [
                ".....", ".....", ".....", ".....", ".....", ".##..", ".##..",
            ],
            ' ' => [
                ".....", ".....", ".....", ".....", ".....", ".....", ".....",
            ],
            _ => [
                "#####", "#...#", "#...#", "#...#", "#...#", "#...#", "#####",
            ],
        };
        let mut out = [0u8; 7];
        for (o, row) in out.iter_mut().zip(rows) {
            *o = row
                .bytes()
                .fold(0u8, |acc, b| (acc << 1) | u8::from(b == b'#'));
        }
        out
    }

    /// Width in image pixels of `text` drawn at `scale`.
    pub fn text_width(text: &str, scale: u32) -> u32 {
        let n = text.chars().count() as u32;
        if n == 0 { 0 } else { (n * ADVANCE - 1) * scale }
    }

    /// Draws `text` with its top-left corner at (x, y); clipped to the image.
    pub fn draw_text(
        image: &mut RgbaImage,
        x: u32,
        y: u32,
        text: &str,
        scale: u32,
        color: Rgba<u8>,
    ) {
        for (k, c) in text.chars().enumerate() {
            let gx = x + k as u32 * ADVANCE * scale;
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits & (1 << (GLYPH_W - 1 - col)) == 0 {
                        continue;
                    }
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let px = gx + col * scale + dx;
                            let py = y + row as u32 * scale + dy;
                            if px < image.width() && py < image.height() {
                                image.put_pixel(px, py, color);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_label_character_has_its_own_glyph() {
        let chars: Vec<char> = ('a'..='z')
            .chain('0'..='9')
            .chain(['-', '_', '.'])
            .collect();
        let unknown = font::glyph('?');
        let mut seen = std::collections::HashSet::new();
        for c in &chars {
            let g = font::glyph(*c);
            assert_ne!(g, unknown, "{c} falls back to the box");
            assert!(g.iter().any(|r| *r != 0), "{c} is blank");
            assert!(g.iter().all(|r| *r < 32), "{c} is wider than 5");
            assert!(seen.insert(g), "{c} looks like another glyph");
        }
        assert_eq!(font::glyph('A'), font::glyph('a'));
    }

    #[test]
    fn contact_sheet_places_tiles_in_a_labelled_grid() {
        let red = RgbaImage::from_pixel(16, 12, Rgba([255, 0, 0, 255]));
        let blue = RgbaImage::from_pixel(16, 12, Rgba([0, 0, 255, 255]));
        let rows = vec!["scene-a".to_string(), "b".to_string()];
        let sheet = contact_sheet(
            &rows,
            &["bump", "normal"],
            &[vec![red.clone(), blue.clone()], vec![blue, red]],
        );
        let label_w = font::text_width("scene-a", LABEL_SCALE) + 2 * GAP;
        let header_h = font::GLYPH_H * LABEL_SCALE + 2 * GAP;
        assert_eq!(sheet.width(), label_w + 2 * (16 + GAP) + GAP);
        assert_eq!(sheet.height(), header_h + 2 * (12 + GAP) + GAP);
        let at = |c: u32, r: u32| {
            sheet
                .get_pixel(label_w + c * (16 + GAP) + 8, header_h + r * (12 + GAP) + 6)
                .0
        };
        assert_eq!(at(0, 0), [255, 0, 0, 255]);
        assert_eq!(at(1, 0), [0, 0, 255, 255]);
        assert_eq!(at(0, 1), [0, 0, 255, 255]);
        // Header and row-label text is drawn in the margins.
        let text = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (y0..y1).any(|y| (x0..x1).any(|x| *sheet.get_pixel(x, y) == SHEET_TEXT))
        };
        assert!(text(label_w, sheet.width(), 0, header_h));
        assert!(text(0, label_w, header_h, sheet.height()));
    }
}
