//! What the figures share: a white canvas with text in DejaVu Sans, and axes that map metres (or
//! any range) to pixels with labelled ticks.
use ab_glyph::{FontRef, PxScale};
use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_rect_mut, draw_line_segment_mut,
    draw_text_mut, text_size,
};
use imageproc::rect::Rect;

pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
pub const GREY: Rgb<u8> = Rgb([150, 150, 150]);
pub const LIGHT: Rgb<u8> = Rgb([225, 225, 225]);
pub const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
pub const GREEN: Rgb<u8> = Rgb([0, 170, 0]);
pub const RED: Rgb<u8> = Rgb([220, 30, 30]);
pub const BLUE: Rgb<u8> = Rgb([30, 90, 200]);
pub const ORANGE: Rgb<u8> = Rgb([235, 140, 20]);

pub struct Canvas {
    pub img: RgbImage,
    font: FontRef<'static>,
}

impl Canvas {
    pub fn new(width: u32, height: u32) -> Canvas {
        let font = FontRef::try_from_slice(dejavu::sans::regular())
            .expect("DejaVu Sans, as the dejavu crate ships it, is a font");
        Canvas {
            img: RgbImage::from_pixel(width, height, WHITE),
            font,
        }
    }

    /// The width and height of `s` at `size` px.
    pub fn text_size(&self, size: f32, s: &str) -> (u32, u32) {
        text_size(PxScale::from(size), &self.font, s)
    }

    /// `s` with its top left corner at (x, y).
    pub fn text(&mut self, x: f32, y: f32, size: f32, s: &str, color: Rgb<u8>) {
        draw_text_mut(
            &mut self.img,
            color,
            x.round() as i32,
            y.round() as i32,
            PxScale::from(size),
            &self.font,
            s,
        );
    }

    /// `s` centred on x, its top at y.
    pub fn text_centred(&mut self, x: f32, y: f32, size: f32, s: &str, color: Rgb<u8>) {
        let (w, _) = self.text_size(size, s);
        self.text(x - w as f32 / 2.0, y, size, s, color);
    }

    /// `s` ending at x, centred on y.
    pub fn text_right(&mut self, x: f32, y: f32, size: f32, s: &str, color: Rgb<u8>) {
        let (w, h) = self.text_size(size, s);
        self.text(x - w as f32, y - h as f32 / 2.0, size, s, color);
    }

    pub fn line(&mut self, a: (f32, f32), b: (f32, f32), color: Rgb<u8>) {
        draw_line_segment_mut(&mut self.img, a, b, color);
    }

    /// A line `width` px wide (parallel strokes).
    pub fn thick_line(&mut self, a: (f32, f32), b: (f32, f32), width: f32, color: Rgb<u8>) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let n = (dx * dx + dy * dy).sqrt().max(1e-6);
        let (nx, ny) = (-dy / n, dx / n);
        let k = width.max(1.0).round() as i32;
        for i in 0..k {
            let o = i as f32 - (k - 1) as f32 / 2.0;
            self.line(
                (a.0 + nx * o, a.1 + ny * o),
                (b.0 + nx * o, b.1 + ny * o),
                color,
            );
        }
    }

    pub fn rect(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, color: Rgb<u8>) {
        let (w, h) = (
            (x1 - x0).abs().max(1.0) as u32,
            (y1 - y0).abs().max(1.0) as u32,
        );
        draw_hollow_rect_mut(
            &mut self.img,
            Rect::at(x0.min(x1) as i32, y0.min(y1) as i32).of_size(w, h),
            color,
        );
    }

    pub fn filled_rect(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, color: Rgb<u8>) {
        let (w, h) = (
            (x1 - x0).abs().max(1.0) as u32,
            (y1 - y0).abs().max(1.0) as u32,
        );
        draw_filled_rect_mut(
            &mut self.img,
            Rect::at(x0.min(x1) as i32, y0.min(y1) as i32).of_size(w, h),
            color,
        );
    }

    pub fn dot(&mut self, at: (f32, f32), r: i32, color: Rgb<u8>) {
        draw_filled_circle_mut(
            &mut self.img,
            (at.0.round() as i32, at.1.round() as i32),
            r,
            color,
        );
    }

    /// An arrow from `a` to `b` with its head at `b`.
    pub fn arrow(&mut self, a: (f32, f32), b: (f32, f32), head: f32, color: Rgb<u8>) {
        self.thick_line(a, b, 2.0, color);
        let ang = (b.1 - a.1).atan2(b.0 - a.0);
        for side in [-0.5f32, 0.5] {
            let back = ang + std::f32::consts::PI + side;
            self.thick_line(
                b,
                (b.0 + head * back.cos(), b.1 + head * back.sin()),
                2.0,
                color,
            );
        }
    }
}

/// A plot area: pixel rectangle `[left, top, right, bottom]` showing `x` left to right and `y`
/// bottom to top.
#[derive(Debug, Clone, Copy)]
pub struct Axes {
    pub px: [f32; 4],
    pub x: [f64; 2],
    pub y: [f64; 2],
}

impl Axes {
    pub fn to_px(&self, x: f64, y: f64) -> (f32, f32) {
        let [l, t, r, b] = self.px;
        let u = l + ((x - self.x[0]) / (self.x[1] - self.x[0])) as f32 * (r - l);
        let v = b - ((y - self.y[0]) / (self.y[1] - self.y[0])) as f32 * (b - t);
        (u, v)
    }

    /// Pixels per unit along x.
    pub fn scale_x(&self) -> f32 {
        (self.px[2] - self.px[0]) / (self.x[1] - self.x[0]) as f32
    }

    /// The frame, and ticks every `step_x` and `step_y` labelled with `fmt_x` and `fmt_y`.
    pub fn draw(
        &self,
        c: &mut Canvas,
        step_x: f64,
        step_y: f64,
        fmt_x: &dyn Fn(f64) -> String,
        fmt_y: &dyn Fn(f64) -> String,
        grid: bool,
    ) {
        let [l, t, r, b] = self.px;
        let ticks = |lo: f64, hi: f64, step: f64| {
            let first = (lo / step - 1e-9).ceil() as i64;
            let last = (hi / step + 1e-9).floor() as i64;
            (first..=last).map(move |k| k as f64 * step)
        };
        for x in ticks(self.x[0], self.x[1], step_x) {
            let (u, _) = self.to_px(x, self.y[0]);
            if grid {
                c.line((u, t), (u, b), LIGHT);
            }
            c.line((u, b), (u, b + 5.0), BLACK);
            c.text_centred(u, b + 7.0, 13.0, &fmt_x(x), BLACK);
        }
        for y in ticks(self.y[0], self.y[1], step_y) {
            let (_, v) = self.to_px(self.x[0], y);
            if grid {
                c.line((l, v), (r, v), LIGHT);
            }
            c.line((l - 5.0, v), (l, v), BLACK);
            c.text_right(l - 8.0, v, 13.0, &fmt_y(y), BLACK);
        }
        c.rect(l, t, r + 1.0, b + 1.0, BLACK);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_map_their_corners_and_text_is_drawn() {
        let a = Axes {
            px: [100.0, 50.0, 300.0, 250.0],
            x: [0.0, 1.0],
            y: [-1.0, 1.0],
        };
        assert_eq!(a.to_px(0.0, -1.0), (100.0, 250.0));
        assert_eq!(a.to_px(1.0, 1.0), (300.0, 50.0));
        assert_eq!(a.to_px(0.5, 0.0), (200.0, 150.0));
        let mut c = Canvas::new(200, 60);
        let (w, h) = c.text_size(20.0, "nerfpush");
        assert!(w > 50 && h > 10, "{w} x {h}");
        c.text(10.0, 10.0, 20.0, "nerfpush", BLACK);
        let dark = c.img.pixels().filter(|p| p.0[0] < 128).count();
        assert!(dark > 50, "{dark} dark pixels");
    }
}
