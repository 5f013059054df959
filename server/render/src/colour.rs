//! Colours: the palette of the bird's-eye view and perceptual colour maps computed in code.

use crona_sim::scene::RoomKind;

/// An opaque sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// From an `[r, g, b]` triple (as [`crona_sim::scene::Category::colour`] gives).
    pub const fn from_array(c: [u8; 3]) -> Rgb {
        Rgb(c[0], c[1], c[2])
    }

    /// Linear mix in sRGB space: `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn mix(self, other: Rgb, t: f32) -> Rgb {
        let t = t.clamp(0.0, 1.0);
        let m = |a: u8, b: u8| (a as f32 + (b as f32 - a as f32) * t).round() as u8;
        Rgb(m(self.0, other.0), m(self.1, other.1), m(self.2, other.2))
    }

    /// Towards white by `t`.
    pub fn lighten(self, t: f32) -> Rgb {
        self.mix(WHITE, t)
    }

    /// Towards black by `t`.
    pub fn darken(self, t: f32) -> Rgb {
        self.mix(Rgb(0, 0, 0), t)
    }

    /// The tiny-skia colour with opacity `alpha` (0..=1).
    pub fn skia(self, alpha: f32) -> tiny_skia::Color {
        tiny_skia::Color::from_rgba8(
            self.0,
            self.1,
            self.2,
            (alpha.clamp(0.0, 1.0) * 255.0) as u8,
        )
    }

    /// Relative luminance proxy (0..=1), for choosing dark or light text on a swatch.
    pub fn luma(self) -> f32 {
        (0.2126 * self.0 as f32 + 0.7152 * self.1 as f32 + 0.0722 * self.2 as f32) / 255.0
    }
}

pub const WHITE: Rgb = Rgb(255, 255, 255);
/// Page background.
pub const PAPER: Rgb = Rgb(255, 255, 255);
/// Walls.
pub const WALL: Rgb = Rgb(38, 40, 46);
/// Main text.
pub const INK: Rgb = Rgb(30, 32, 38);
/// Secondary text (subtitles, room names).
pub const INK_SOFT: Rgb = Rgb(96, 100, 110);
/// Grid nodes of the largest component.
pub const NODE: Rgb = Rgb(70, 84, 110);
/// Grid nodes of other (disconnected) components.
pub const NODE_ISOLATED: Rgb = Rgb(214, 63, 52);
/// Grid edges.
pub const EDGE: Rgb = Rgb(150, 162, 185);
/// Target highlight (outline and star).
pub const TARGET: Rgb = Rgb(200, 20, 60);
/// Floor outside every room (behind the scene): only visible through gaps.
pub const OUTSIDE: Rgb = Rgb(243, 244, 246);

/// Agent colours: agent 0 blue, 1 green, 2 orange, 3 purple (then repeating, darker).
pub fn agent(index: usize) -> Rgb {
    const AGENTS: [Rgb; 4] = [
        Rgb(31, 119, 230),
        Rgb(22, 160, 70),
        Rgb(245, 130, 20),
        Rgb(140, 70, 200),
    ];
    let base = AGENTS[index % AGENTS.len()];
    base.darken(0.25 * (index / AGENTS.len()) as f32)
}

/// Floor fill of a room: a very light tint by kind.
pub fn room_floor(kind: RoomKind) -> Rgb {
    let tint = match kind {
        RoomKind::Studio => Rgb(232, 214, 180),
        RoomKind::Living => Rgb(236, 206, 160),
        RoomKind::Dining => Rgb(240, 190, 150),
        RoomKind::Kitchen => Rgb(236, 226, 150),
        RoomKind::Bedroom => Rgb(176, 198, 236),
        RoomKind::Bathroom => Rgb(160, 220, 224),
        RoomKind::Hallway | RoomKind::Corridor => Rgb(200, 200, 204),
        RoomKind::Office => Rgb(184, 222, 176),
        RoomKind::Hall => Rgb(214, 196, 230),
        RoomKind::Storage => Rgb(214, 196, 176),
    };
    tint.lighten(0.72)
}

/// Perceptual colour maps for images of scalar fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ColourMap {
    /// Matplotlib's viridis (dark blue-purple → yellow).
    #[default]
    Viridis,
    /// Matplotlib's magma (black → purple → cream).
    Magma,
    /// Google's turbo (blue → green → red), a smooth rainbow.
    Turbo,
    /// Black → white.
    Gray,
}

impl ColourMap {
    /// The colour of `t` in 0..=1 (clamped; NaN gives the map's start).
    pub fn at(self, t: f32) -> Rgb {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let rgb = match self {
            ColourMap::Viridis => poly6(t, &VIRIDIS),
            ColourMap::Magma => poly6(t, &MAGMA),
            ColourMap::Turbo => turbo(t),
            ColourMap::Gray => [t, t, t],
        };
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        Rgb(q(rgb[0]), q(rgb[1]), q(rgb[2]))
    }
}

/// Degree-6 polynomial fits of matplotlib's maps (coefficients c0..c6 per channel).
const VIRIDIS: [[f32; 3]; 7] = [
    [0.277_727_33, 0.005_407_344_5, 0.334_099_8],
    [0.105_093_04, 1.404_613_5, 1.384_590_2],
    [-0.330_861_83, 0.214_847_56, 0.095_095_16],
    [-4.634_230_6, -5.799_101, -19.332_441],
    [6.228_27, 14.179_933, 56.690_55],
    [4.776_385, -13.745_145, -65.353_035],
    [-5.435_456, 4.645_852_6, 26.312_435],
];
const MAGMA: [[f32; 3]; 7] = [
    [-0.002_136_485, -0.000_749_655, -0.005_386_128],
    [0.251_660_54, 0.677_523_24, 2.494_026_6],
    [8.353_717, -3.577_719_5, 0.314_467_9],
    [-27.668_733, 14.264_731, -13.649_213],
    [52.176_14, -27.943_606, 12.944_169],
    [-50.768_524, 29.046_583, 4.234_153],
    [18.655_705, -11.489_774, -5.601_961_5],
];

fn poly6(t: f32, c: &[[f32; 3]; 7]) -> [f32; 3] {
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        *o = c.iter().rev().fold(0.0, |acc, ck| acc * t + ck[k]);
    }
    out
}

/// Google's polynomial approximation of turbo.
fn turbo(t: f32) -> [f32; 3] {
    const R4: [f32; 4] = [0.135_721_38, 4.615_392_6, -42.660_324, 132.131_08];
    const G4: [f32; 4] = [0.091_402_61, 2.194_188_4, 4.842_966_6, -14.185_033];
    const B4: [f32; 4] = [0.106_673_3, 12.641_946, -60.582_047, 110.362_77];
    const R2: [f32; 2] = [-152.942_4, 59.286_38];
    const G2: [f32; 2] = [4.277_299, 2.829_566];
    const B2: [f32; 2] = [-89.903_11, 27.348_25];
    let v4 = [1.0, t, t * t, t * t * t];
    let v2 = [v4[2] * v4[2], v4[2] * v4[3]];
    let dot = |a: [f32; 4], b: [f32; 2]| {
        a[0] * v4[0] + a[1] * v4[1] + a[2] * v4[2] + a[3] * v4[3] + b[0] * v2[0] + b[1] * v2[1]
    };
    [dot(R4, R2), dot(G4, G2), dot(B4, B2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_and_magma_endpoints_match_matplotlib() {
        let close = |a: Rgb, b: Rgb| {
            (a.0 as i32 - b.0 as i32).abs() <= 6
                && (a.1 as i32 - b.1 as i32).abs() <= 6
                && (a.2 as i32 - b.2 as i32).abs() <= 6
        };
        assert!(close(ColourMap::Viridis.at(0.0), Rgb(68, 1, 84)));
        assert!(close(ColourMap::Viridis.at(1.0), Rgb(253, 231, 37)));
        assert!(close(ColourMap::Magma.at(0.0), Rgb(0, 0, 4)));
        assert!(close(ColourMap::Magma.at(1.0), Rgb(252, 253, 191)));
        assert!(ColourMap::Turbo.at(0.5).1 > 200);
    }
}
