//! Colours: a qualitative palette for regions and series, a sequential map
//! for heat maps.

use plotters::style::RGBColor;

/// Qualitative palette (Tableau 20, reordered so that neighbouring indices
/// differ in hue first, then in lightness).
const PALETTE: [(u8, u8, u8); 20] = [
    (0x1f, 0x77, 0xb4),
    (0xff, 0x7f, 0x0e),
    (0x2c, 0xa0, 0x2c),
    (0xd6, 0x27, 0x28),
    (0x94, 0x67, 0xbd),
    (0x8c, 0x56, 0x4b),
    (0xe3, 0x77, 0xc2),
    (0x7f, 0x7f, 0x7f),
    (0xbc, 0xbd, 0x22),
    (0x17, 0xbe, 0xcf),
    (0xae, 0xc7, 0xe8),
    (0xff, 0xbb, 0x78),
    (0x98, 0xdf, 0x8a),
    (0xff, 0x98, 0x96),
    (0xc5, 0xb0, 0xd5),
    (0xc4, 0x9c, 0x94),
    (0xf7, 0xb6, 0xd2),
    (0xc7, 0xc7, 0xc7),
    (0xdb, 0xdb, 0x8d),
    (0x9e, 0xda, 0xe5),
];

/// Number of distinct colours before [`colour_hex`] repeats.
pub const PALETTE_LEN: usize = PALETTE.len();

/// Viridis anchor colours at 0, 1/8, ..., 1; interpolated linearly between.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (0x44, 0x01, 0x54),
    (0x47, 0x2d, 0x7b),
    (0x3b, 0x52, 0x8b),
    (0x2c, 0x72, 0x8e),
    (0x21, 0x91, 0x8c),
    (0x28, 0xae, 0x80),
    (0x5e, 0xc9, 0x62),
    (0xad, 0xdc, 0x30),
    (0xfd, 0xe7, 0x25),
];

/// Colour `index` of the qualitative palette (cycles after [`PALETTE_LEN`]).
pub(crate) fn colour(index: usize) -> RGBColor {
    let (r, g, b) = PALETTE[index % PALETTE_LEN];
    RGBColor(r, g, b)
}

/// The sequential heat-map colour at `t` in `[0, 1]` (clamped; NaN gives 0).
pub(crate) fn heat_colour(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let frac = pos - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * frac).round() as u8;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Colour `index` of the qualitative palette as `#RRGGBB` (as written in the SVG).
pub fn colour_hex(index: usize) -> String {
    hex(colour(index))
}

/// The heat-map colour at `t` in `[0, 1]` as `#RRGGBB`.
pub fn heat_colour_hex(t: f64) -> String {
    hex(heat_colour(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_map_ends_are_the_anchor_colours() {
        assert_eq!(heat_colour_hex(0.0), "#440154");
        assert_eq!(heat_colour_hex(1.0), "#FDE725");
        assert_eq!(heat_colour_hex(2.0), "#FDE725");
        assert_eq!(heat_colour_hex(-1.0), "#440154");
    }

    #[test]
    fn palette_cycles() {
        assert_eq!(colour_hex(0), colour_hex(PALETTE_LEN));
        assert_ne!(colour_hex(0), colour_hex(1));
    }
}
