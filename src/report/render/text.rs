//! Numbers on the PNG renders: a 5 × 7 pixel font of the characters a colour-bar or scale-bar label needs
//! (digits, `.`, `-`, `+`, `e`, `m`, `µ`, space), drawn straight into the RGB buffer. The bitmap backend has no
//! font without a font file and a TrueType rasteriser, and CI machines have no system fonts; these labels need
//! only these 16 glyphs, so they are drawn from this table.

/// Glyph width and height (px) and the advance per character (one blank column).
pub const GLYPH_W: u32 = 5;
pub const GLYPH_H: u32 = 7;
pub const ADVANCE: u32 = GLYPH_W + 1;

/// Rows of a glyph, top first; bit 4 is the leftmost pixel.
fn glyph(c: char) -> Option<[u8; 7]> {
    Some(match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E],
        'm' => [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11],
        'µ' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x1D],
        ' ' => [0; 7],
        _ => return None,
    })
}

/// Width of `s` in pixels at font scale `k` (no trailing blank column).
pub fn width(s: &str, k: u32) -> u32 {
    let n = s.chars().count() as u32;
    if n == 0 { 0 } else { (n * ADVANCE - 1) * k }
}

/// Whether pixel (dx, dy) of the text `s`, relative to its top-left corner, is ink. Characters outside the font
/// are drawn as blanks.
pub fn ink(s: &str, dx: u32, dy: u32) -> bool {
    if dy >= GLYPH_H {
        return false;
    }
    let (k, col) = ((dx / ADVANCE) as usize, dx % ADVANCE);
    if col >= GLYPH_W {
        return false;
    }
    s.chars()
        .nth(k)
        .and_then(glyph)
        .is_some_and(|rows| rows[dy as usize] >> (GLYPH_W - 1 - col) & 1 == 1)
}

/// Draws `s` in `colour` at font scale `k` (each font pixel a k × k block) with its top-left corner at (x, y)
/// into a row-major RGB buffer of width `w` and height `h`; pixels outside the buffer are skipped.
pub fn draw(rgb: &mut [u8], (w, h): (u32, u32), (x, y): (i64, i64), s: &str, k: u32, colour: [u8; 3]) {
    let k = k.max(1);
    for dy in 0..GLYPH_H * k {
        for dx in 0..width(s, k) {
            if ink(s, dx / k, dy / k) {
                put(rgb, (w, h), x + dx as i64, y + dy as i64, colour);
            }
        }
    }
}

/// Paints the box of `s` at scale `k`, with a 1 px border, white (the background of a label).
pub fn clear(rgb: &mut [u8], (w, h): (u32, u32), (x, y): (i64, i64), s: &str, k: u32) {
    for dy in -1..=(GLYPH_H * k.max(1)) as i64 {
        for dx in -1..=width(s, k.max(1)) as i64 {
            put(rgb, (w, h), x + dx, y + dy, [255, 255, 255]);
        }
    }
}

fn put(rgb: &mut [u8], (w, h): (u32, u32), px: i64, py: i64, colour: [u8; 3]) {
    if px >= 0 && py >= 0 && px < w as i64 && py < h as i64 {
        let o = 3 * (py as usize * w as usize + px as usize);
        rgb[o..o + 3].copy_from_slice(&colour);
    }
}

/// A colour-bar value in at most 3 significant digits: plain between 0.01 and 10 000, else `1.23e-13`; exact
/// zero is `0`.
pub fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return if x.is_nan() {
            "-".into()
        } else if x == 0.0 {
            "0".into()
        } else {
            format!("{x}")
        };
    }
    let a = x.abs();
    if (1e-2..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).clamp(0, 4) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        return s;
    }
    let s = format!("{x:.2e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let m = if m.contains('.') {
        m.trim_end_matches('0').trim_end_matches('.')
    } else {
        m
    };
    format!("{m}e{e}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_three_significant_digits() {
        for (x, s) in [
            (0.0, "0"),
            (4.0, "4"),
            (0.125, "0.125"),
            (0.01, "0.01"),
            (0.0123456, "0.0123"),
            (-0.5, "-0.5"),
            (1234.5, "1234"),
            (3.2149e-13, "3.21e-13"),
            (2.5e-12, "2.5e-12"),
            (1.0e5, "1e5"),
        ] {
            assert_eq!(number(x), s, "{x}");
        }
    }

    #[test]
    fn the_font_covers_every_label_and_its_glyphs_differ() {
        let chars = "0123456789.-+emµ ";
        for c in chars.chars() {
            assert!(glyph(c).is_some(), "{c:?}");
        }
        let glyphs: std::collections::BTreeSet<[u8; 7]> = chars.chars().filter_map(glyph).collect();
        assert_eq!(glyphs.len(), chars.chars().count());
        for x in [0.0, 7.5e-4, 3.2e-13, -12.0, 4096.0] {
            assert!(number(x).chars().all(|c| glyph(c).is_some()), "{}", number(x));
        }
        // '1' is a vertical stroke with a flag and a foot.
        assert!(ink("1", 2, 0) && ink("1", 2, 3) && ink("1", 1, 6) && ink("1", 3, 6) && !ink("1", 0, 3));
        assert_eq!((width("1 m", 1), width("1 m", 2)), (17, 34));
        assert!(!ink("11", 5, 3), "blank column between characters");
    }

    #[test]
    fn drawing_clips_at_the_buffer_edges() {
        let (w, h) = (8u32, 5u32);
        let mut rgb = vec![255u8; (3 * w * h) as usize];
        draw(&mut rgb, (w, h), (-2, -3), "88", 1, [0, 0, 0]);
        let black = rgb.chunks(3).filter(|p| p == &[0, 0, 0]).count();
        let expected = (0..w)
            .flat_map(|x| (0..h).map(move |y| (x, y)))
            .filter(|&(x, y)| ink("88", x + 2, y + 3))
            .count();
        assert!(black > 0);
        assert_eq!(black, expected);
        // At scale 2 every font pixel is a 2 × 2 block.
        let mut big = vec![255u8; (3 * 20 * 20) as usize];
        draw(&mut big, (20, 20), (0, 0), "1", 2, [0, 0, 0]);
        let black2 = big.chunks(3).filter(|p| p == &[0, 0, 0]).count();
        let ink1 = (0..GLYPH_W)
            .flat_map(|x| (0..GLYPH_H).map(move |y| (x, y)))
            .filter(|&(x, y)| ink("1", x, y))
            .count();
        assert_eq!(black2, 4 * ink1);
    }
}
