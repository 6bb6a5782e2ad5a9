//! Output of every figure: SVG or PNG chosen by the output's extension, with
//! one embedded font so that a PNG renders the same on a machine without
//! system fonts, written atomically so that a failed figure leaves no file.

use super::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// DejaVu Sans (fonts-dejavu-core; Bitstream Vera licence, see
/// `trainer/assets/fonts/LICENSE`), the only font every figure uses.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

static FONTS: OnceLock<bool> = OnceLock::new();

/// Registers the embedded font under the family names plotters asks for
/// (`sans-serif`, `serif`, `monospace`). Called by [`render`]; idempotent.
///
/// # Errors
/// [`PlotError::Draw`] if the embedded font does not parse (a broken build).
pub fn register_fonts() -> Result<(), PlotError> {
    let ok = *FONTS.get_or_init(|| {
        ["sans-serif", "serif", "monospace"].iter().all(|family| {
            plotters::style::register_font(family, FontStyle::Normal, DEJAVU_SANS).is_ok()
        })
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Draw {
            path: "DejaVuSans.ttf".into(),
            msg: "the embedded font does not parse".into(),
        })
    }
}

/// The file format of a figure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics (`.svg`).
    Svg,
    /// A 24-bit RGB PNG bitmap (`.png`) of the same pixel size.
    Png,
}

impl Format {
    /// The format named by `out`'s extension (`.svg` or `.png`, any case).
    ///
    /// # Errors
    /// [`PlotError::Extension`] for any other extension or none.
    pub fn of(out: &Path) -> Result<Self, PlotError> {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(PlotError::Extension(out.display().to_string())),
        }
    }
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Its size in pixels (width, height), the same for SVG and PNG.
    fn size(&self) -> (u32, u32);
    /// Draws it on `root` (already filled white).
    ///
    /// # Errors
    /// The backend's message.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Turns any displayable error into the message of a [`Figure::draw`].
pub fn msg<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Draws `fig` and writes it to `out` as SVG or PNG by the extension. The
/// file appears only when complete: it is written to a temporary file in
/// the same directory and renamed into place.
///
/// # Errors
/// [`PlotError::Extension`] for an output that is neither `.svg` nor `.png`
/// (checked before anything is drawn); [`PlotError::Draw`] if drawing or
/// writing fails.
pub fn render<F: Figure>(fig: &F, out: &Path) -> Result<(), PlotError> {
    let format = Format::of(out)?;
    register_fonts()?;
    let draw_err = |msg: String| PlotError::Draw {
        path: out.display().to_string(),
        msg,
    };
    let (w, h) = fig.size();
    let bytes = match format {
        Format::Svg => {
            let mut s = String::new();
            {
                let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(|e| draw_err(msg(e)))?;
                fig.draw(&root).map_err(draw_err)?;
                root.present().map_err(|e| draw_err(msg(e)))?;
            }
            s.into_bytes()
        }
        Format::Png => {
            let mut buf = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(|e| draw_err(msg(e)))?;
                fig.draw(&root).map_err(draw_err)?;
                root.present().map_err(|e| draw_err(msg(e)))?;
            }
            encode_png(&buf, w, h).map_err(|e| draw_err(msg(e)))?
        }
    };
    crate::fsio::write_atomic(out, &bytes).map_err(|e| draw_err(msg(e)))
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut wr = enc.write_header()?;
        wr.write_image_data(rgb)?;
        wr.finish()?;
    }
    Ok(out)
}
