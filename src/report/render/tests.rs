use super::*;

fn grid_box() -> ([f64; 3], Vec<[f64; 3]>, Vec<f64>, Vec<f64>) {
    // 4 × 2 × 4 spheres of radius 0.4 on a unit lattice in a 4 × 2 × 4 box, value = x.
    let mut x = Vec::new();
    for i in 0..4 {
        for j in 0..2 {
            for k in 0..4 {
                x.push([i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5]);
            }
        }
    }
    let r = vec![0.4; x.len()];
    let v = x.iter().map(|p| p[0]).collect();
    ([4.0, 2.0, 4.0], x, r, v)
}

#[test]
fn viridis_ends_and_clamping() {
    assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
    assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    assert_eq!(viridis(-3.0), viridis(0.0));
    assert_eq!(viridis(f64::NAN), viridis(0.0));
    assert_eq!(
        viridis(0.55),
        RGBColor(34, 157, 136),
        "midpoint of the 0.5 and 0.6 anchors"
    );
}

#[test]
fn box_view_pixels_match_the_layout() {
    let (l, x, r, v) = grid_box();
    let [side, _] = box_views(&x, &r, &v, l, (0.0, 4.0), 200);
    let (s, h) = side.layout();
    let (w, h2, rgb) = render_rgb(&side).unwrap();
    assert_eq!((w, h2), (200, h));
    // Plot width 200 - 16 - 24 = 160 px for 4 m: 40 px/m; height 2 m · 40 + 11 + 13 (margins) = 104 px.
    assert_eq!(side.margins(), (11, 13));
    assert_eq!((s, h), (40.0, 104));
    let at = |px: u32, py: u32| {
        let o = 3 * (py * w + px) as usize;
        RGBColor(rgb[o], rgb[o + 1], rgb[o + 2])
    };
    // Centre of the sphere at (x, y) = (0.5, 0.5): pixel (8 + 20, 104 - 13 - 20); value 0.5 of 4 → t = 0.125.
    assert_eq!(at(28, 71), viridis(0.125));
    // Sphere at x = 3.5 → t = 0.875.
    assert_eq!(at(8 + 140, 71), viridis(0.875));
    // Between spheres (gap of 0.2 m = 8 px at u = 1.0 m, v = 1.0 m) the background is white.
    assert_eq!(at(8 + 40, 104 - 13 - 40), WHITE);
}

#[test]
fn png_decodes_with_size_and_colours() {
    let (l, x, r, v) = grid_box();
    let [_, front] = box_views(&x, &r, &v, l, (0.0, 4.0), 240);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("front.png");
    let (w, h) = write_png(&path, &front).unwrap();
    let img = image::open(&path).unwrap().to_rgb8();
    assert_eq!((img.width(), img.height()), (w, h));
    let distinct: std::collections::BTreeSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 10, "{} colours", distinct.len());
    // Front view (z–y): the nearest spheres (x = 0.5, value 0.5) hide the others: every sphere centre shows
    // viridis(0.125).
    let c = viridis(0.125);
    let n = img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
    assert!(n > 8 * 200, "{n} front pixels");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no temp file left");
}

/// The scale bar is a 1-2-5 length of at most a quarter of the view, drawn black in the bottom margin from the plot
/// area's left edge over round(L · s) px, and named in the caption.
#[test]
fn scale_bar_has_a_round_length_and_its_pixels() {
    let (l, x, r, v) = grid_box();
    let [side, _] = box_views(&x, &r, &v, l, (0.0, 4.0), 200);
    // A quarter of 4 m is 1 m: the bar is 1 m = 40 px.
    assert_eq!(side.scale_bar_m(), 1.0);
    assert_eq!(side.scale_bar_label(), "scale bar (bottom left) 1 m");
    let (w, h, rgb) = render_rgb(&side).unwrap();
    let at = |px: u32, py: u32| {
        let k = 3 * (py * w + px) as usize;
        RGBColor(rgb[k], rgb[k + 1], rgb[k + 2])
    };
    let y = h - 7; // the bar's middle row: the middle of the number row below the plot
    assert_eq!(at(8, y), BLACK);
    assert_eq!(at(8 + 20, y), BLACK);
    assert_eq!(at(8 + 40, y), BLACK);
    assert_eq!(at(8 + 45, y), WHITE);
    let mm = Picture {
        bounds: [0.0, 25e-3, 0.0, 10e-3],
        ..side
    };
    assert!((mm.scale_bar_m() - 5e-3).abs() < 1e-15);
    assert_eq!(mm.scale_bar_label(), "scale bar (bottom left) 5 mm");
}

/// The colour range is written at the ends of the colour bar (right-aligned to it, in the top and bottom margins)
/// and the scale bar's length beside the bar, pixel for pixel in the 5 × 7 font, on a white margin.
#[test]
fn colour_range_and_scale_bar_length_are_drawn_as_numbers() {
    let (l, x, r, v) = grid_box();
    let [side, _] = box_views(&x, &r, &v, l, (0.0, 4.0), 200);
    let (w, h, rgb) = render_rgb(&side).unwrap();
    let at = |px: u32, py: u32| {
        let k = 3 * (py * w + px) as usize;
        RGBColor(rgb[k], rgb[k + 1], rgb[k + 2])
    };
    let check = |s: &str, x0: u32, y0: u32| {
        let mut inked = 0;
        for dy in 0..text::GLYPH_H {
            for dx in 0..text::width(s, 1) {
                let want = if text::ink(s, dx, dy) { BLACK } else { WHITE };
                assert_eq!(at(x0 + dx, y0 + dy), want, "{s:?} pixel ({dx}, {dy})");
                inked += usize::from(want == BLACK);
            }
        }
        assert!(inked > 5, "{s:?}");
    };
    assert_eq!(
        (text::number(0.0), text::number(4.0)),
        ("0".to_string(), "4".to_string())
    );
    assert_eq!(side.text_scale(), 1);
    check("4", w - MARGIN - text::width("4", 1), 1);
    check("0", w - MARGIN - text::width("0", 1), h - text::GLYPH_H - 2);
    assert_eq!(side.scale_bar_text(), "1 m");
    check("1 m", MARGIN + 40 + 8, h - text::GLYPH_H - 2);
}
