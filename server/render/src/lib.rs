//! crona-render: pictures of scenes, episodes and sensors, as PNG bytes — what the `crona`
//! command line and a server's render requests draw; crona-sim itself draws nothing.
//!
//! Pure Rust: [`tiny_skia`] draws anti-aliased paths and encodes the PNG, `ab_glyph`
//! rasterises DejaVu Sans (embedded through the `dejavu` crate) for labels. Nothing here touches
//! the file system; callers write the bytes where they like.
//!
//! - [`birds_eye`]: a top-down map of a [`World`](crona_sim::World) in the style of the paper's
//!   figures and Habitat/SoundSpaces top-down maps: tinted room floors with names, walls with
//!   their door gaps, objects as oriented boxes coloured by category, the navigation grid
//!   (nodes outside the largest component in red), a legend, a 1 m / 5 m scale bar and a
//!   title. An [`Overlay`] adds episode content: agent start poses as arrows, highlighted
//!   target objects with their goal nodes ringed, and per-agent trajectories.
//! - [`depth_image`], [`depth_image_with_colour_bar`] and [`depth_image_titled`]: a depth map
//!   with a perceptual colour map (near is bright), with a colour bar and a title.
//! - [`spectrogram_image`], [`rgb_image`], [`heatmap`] and [`gray_image`]: images of other
//!   sensor arrays; [`spectrogram_figure`]: a spectrogram with a title, named panels (ears),
//!   frequency and time axes and a colour bar.
//!
//! Every function validates its input and returns a [`RenderError`] instead of panicking.
//!
//! ```no_run
//! use crona_render::{birds_eye, Overlay, Style};
//! let world = crona_sim::world::benchmark_world("ranch")?;
//! let png = birds_eye(&world, &Overlay::default(), &Style::default())?;
//! std::fs::write("ranch.png", png)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod birds_eye;
pub mod colour;
mod depth;
mod field;
mod labels;
mod paint;
mod spectrogram;
pub mod text;

pub use birds_eye::{Overlay, Style, birds_eye};
pub use colour::{ColourMap, Rgb};
pub use depth::{depth_image, depth_image_titled, depth_image_with_colour_bar};
pub use field::{gray_image, heatmap, rgb_image, spectrogram_image};
pub use spectrogram::{SpectrogramAxes, SpectrogramLayout, spectrogram_figure, spectrogram_layout};

/// Largest width or height of a picture, pixels.
pub const MAX_SIDE_PX: u32 = 16_384;

/// Why a picture could not be made. Every case is a problem with the input.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A buffer's length does not match the shape it was given with.
    #[error("{what} has {actual} values, expected {expected}")]
    BufferLength {
        what: &'static str,
        expected: usize,
        actual: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}[{index}] is {value}, not a finite number")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f32,
    },
    /// A value lies outside its documented range.
    #[error("{what}[{index}] is {value}, outside {range}")]
    OutOfRange {
        what: &'static str,
        index: usize,
        value: f32,
        range: &'static str,
    },
    /// A grid node index is not a node of the world's grid.
    #[error("{what}: node {node} is out of range (the grid has {nodes} nodes)")]
    NodeOutOfRange {
        what: String,
        node: u32,
        nodes: usize,
    },
    /// A heading index is not one of 0..=3.
    #[error("{what}: heading {heading} is out of range (0..=3)")]
    HeadingOutOfRange { what: String, heading: u8 },
    /// An object index is not an object of the scene.
    #[error("target object {object} is out of range (the scene has {objects} objects)")]
    ObjectOutOfRange { object: usize, objects: usize },
    /// A size or style parameter is unusable (zero, negative or non-finite).
    #[error("invalid {what}: {problem}")]
    InvalidParameter { what: &'static str, problem: String },
    /// The picture would be empty or larger than [`MAX_SIDE_PX`] on a side.
    #[error(
        "a picture of {width_px} × {height_px} px is empty or too large (max {MAX_SIDE_PX} px a side)"
    )]
    ImageSize { width_px: u64, height_px: u64 },
    /// The embedded font did not parse (a build problem, not an input problem).
    #[error("the embedded font failed to load")]
    Font,
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// A new pixmap of the given size, checked against [`MAX_SIDE_PX`].
fn new_pixmap(width_px: u64, height_px: u64) -> Result<tiny_skia::Pixmap, RenderError> {
    let err = RenderError::ImageSize {
        width_px,
        height_px,
    };
    if width_px == 0
        || height_px == 0
        || width_px > MAX_SIDE_PX as u64
        || height_px > MAX_SIDE_PX as u64
    {
        return Err(err);
    }
    tiny_skia::Pixmap::new(width_px as u32, height_px as u32).ok_or(err)
}

fn encode(pixmap: &tiny_skia::Pixmap) -> Result<Vec<u8>, RenderError> {
    pixmap
        .encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

/// Checks that every value is finite.
fn check_finite(what: &'static str, values: &[f32]) -> Result<(), RenderError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(RenderError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests;
