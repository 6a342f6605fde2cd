//! The loss curves as a PNG: training and validation loss against epoch, log scale.
use crate::model::Epoch;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

const W: u32 = 800;
const H: u32 = 500;
const MARGIN: f32 = 50.0;
pub const TRAIN: Rgb<u8> = Rgb([30, 90, 200]);
pub const VAL: Rgb<u8> = Rgb([220, 80, 20]);

/// Train (blue) and validation (orange) loss, log10 of the loss from bottom to top, epochs left
/// to right; light grey lines at each power of ten.
pub fn draw(curve: &[Epoch]) -> RgbImage {
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    let finite: Vec<f64> = curve
        .iter()
        .flat_map(|e| [e.train_loss, e.val_loss])
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if curve.is_empty() || finite.is_empty() {
        return img;
    }
    let lo = finite
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min)
        .log10()
        .floor();
    let hi = finite
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max)
        .log10()
        .ceil()
        .max(lo + 1.0);
    let (x0, x1, y0, y1) = (
        MARGIN,
        W as f32 - MARGIN / 2.0,
        H as f32 - MARGIN,
        MARGIN / 2.0,
    );
    let n = curve.len().max(2) as f32 - 1.0;
    let px = |i: usize| x0 + (x1 - x0) * i as f32 / n;
    let py = |v: f64| y0 + (y1 - y0) * ((v.log10() - lo) / (hi - lo)) as f32;
    let mut decade = lo;
    while decade <= hi {
        let y = py(10f64.powf(decade));
        draw_line_segment_mut(&mut img, (x0, y), (x1, y), Rgb([225, 225, 225]));
        decade += 1.0;
    }
    draw_hollow_rect_mut(
        &mut img,
        Rect::at(x0 as i32, y1 as i32).of_size((x1 - x0) as u32, (y0 - y1) as u32),
        Rgb([0, 0, 0]),
    );
    for (pick, color) in [(0, TRAIN), (1, VAL)] {
        let value = |e: &Epoch| if pick == 0 { e.train_loss } else { e.val_loss };
        for (i, w) in curve.windows(2).enumerate() {
            let (a, b) = (value(&w[0]), value(&w[1]));
            if a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0 {
                draw_line_segment_mut(&mut img, (px(i), py(a)), (px(i + 1), py(b)), color);
            }
        }
    }
    img
}
