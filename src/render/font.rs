//! Text for the frame overlay and the plots: a real font rasteriser (ab_glyph) with a bundled open font, DejaVu
//! Sans (Bitstream Vera licence, `fonts/LICENSE-DejaVu.txt`), antialiased onto RGBA images.
//!
//! Sizes are in the units the layouts use: `scale` multiplies the capital height [`GLYPH_H`] and the line
//! spacing [`LINE_H`]; widths come from [`text_width`] (the font is proportional).

use std::sync::OnceLock;

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

/// Capital height, pixels at scale 1.
pub(crate) const GLYPH_H: u32 = 7;
/// Line spacing, pixels at scale 1.
pub(crate) const LINE_H: u32 = 9;

/// DejaVu Sans' capital height over its ascent-to-descent height (1556 / 2384 font units of a 2048 em): the pixel
/// size that gives capitals [`GLYPH_H`] pixels tall.
const CAP_HEIGHT_OVER_PX: f32 = 0.653;

/// The bundled font file (also the plots', through plotters).
pub(crate) const FONT_TTF: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_TTF).expect("the bundled DejaVu Sans parses"))
}

/// The font's pixel size for a layout scale.
fn px_scale(scale: u32) -> PxScale {
    PxScale::from(GLYPH_H as f32 * scale.max(1) as f32 / CAP_HEIGHT_OVER_PX)
}

/// Whether the font has a glyph for `c` (else it draws its "missing" box).
#[cfg(test)]
pub(crate) fn has_glyph(c: char) -> bool {
    c == ' ' || font().glyph_id(c).0 != 0
}

/// Width of `text` in pixels at `scale` (advances and kerning, rounded up).
pub(crate) fn text_width(text: &str, scale: u32) -> u32 {
    let f = font().as_scaled(px_scale(scale));
    let mut w = 0.0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            w += f.kern(p, id);
        }
        w += f.h_advance(id);
        prev = Some(id);
    }
    w.ceil().max(0.0) as u32
}

/// Draws `text` with its top-left corner at (`x`, `y`) (the top of the capitals), antialiased over what is there;
/// pixels outside the image are clipped.
pub(crate) fn draw_text(
    img: &mut image::RgbaImage,
    x: i64,
    y: i64,
    text: &str,
    scale: u32,
    colour: [u8; 3],
) {
    let f = font().as_scaled(px_scale(scale));
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    // The capitals' top at y: the baseline lies one capital height below.
    let baseline = y as f32 + GLYPH_H as f32 * scale.max(1) as f32;
    let mut caret = x as f32;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            caret += f.kern(p, id);
        }
        let glyph = id.with_scale_and_position(f.scale(), point(caret, baseline));
        caret += f.h_advance(id);
        prev = Some(id);
        if caret < 0.0 {
            continue;
        }
        if caret as i64 - f.h_advance(id) as i64 >= w {
            break;
        }
        let Some(outline) = font().outline_glyph(glyph) else {
            continue;
        };
        let b = outline.px_bounds();
        outline.draw(|gx, gy, cov| {
            let (xx, yy) = (
                b.min.x as i64 + i64::from(gx),
                b.min.y as i64 + i64::from(gy),
            );
            if cov <= 0.0 || !(0..w).contains(&xx) || !(0..h).contains(&yy) {
                return;
            }
            let a = cov.min(1.0);
            let p = img.get_pixel_mut(xx as u32, yy as u32);
            for (ch, c) in p.0.iter_mut().zip(colour) {
                *ch = (*ch as f32 * (1.0 - a) + c as f32 * a).round() as u8;
            }
            p.0[3] = p.0[3].max((a * 255.0).round() as u8);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_labels_characters_have_glyphs_and_lowercase_differs_from_uppercase() {
        let required = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-+e :=/()%|\u{00b5}\u{00b0}";
        for c in required.chars() {
            assert!(has_glyph(c), "no glyph for {c:?}");
        }
        // "p" is not drawn as "P" (the bitmap font's fault that this font replaced).
        let draw = |t: &str| {
            let mut img = image::RgbaImage::from_pixel(40, 30, image::Rgba([255, 255, 255, 255]));
            draw_text(&mut img, 2, 4, t, 2, [0, 0, 0]);
            img
        };
        assert_ne!(draw("p").as_raw(), draw("P").as_raw());
        // Proportional: "i" is narrower than "m", and widths scale with the scale.
        assert!(text_width("i", 1) < text_width("m", 1));
        let (w1, w2) = (text_width("temperature", 1), text_width("temperature", 2));
        assert!(w2 + 2 >= 2 * w1 && w2 <= 2 * w1 + 2, "{w1} {w2}");
    }

    #[test]
    fn draw_text_clips_and_sets_pixels() {
        let mut img = image::RgbaImage::from_pixel(20, 10, image::Rgba([0, 0, 0, 255]));
        draw_text(&mut img, -3, -2, "H1", 1, [255, 255, 255]);
        draw_text(&mut img, 15, 5, "WWW", 2, [255, 255, 255]);
        let lit = img.pixels().filter(|p| p.0[0] > 128).count();
        assert!(lit > 10);
        assert_eq!(text_width("", 3), 0);
        assert!(text_width("ab", 2) > text_width("a", 2));
    }
}
