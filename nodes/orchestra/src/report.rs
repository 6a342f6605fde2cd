//! A run's report figure, from its bag alone: the NeRF contour at each pose from start to end
//! (grey, darker as the pushes go on, the last one blue), each push as a red arrow from its contact
//! point along its direction and length, and the goal's contour in green; the workspace outlined.
use crate::figure::{Axes, Canvas, BLACK, BLUE, GREEN, GREY, RED};
use crate::{Error, Result};
use graph::bag::BagReader;
use image::{Rgb, RgbImage};
use nerfpush_msgs::{cdr, PolygonStamped, PushResult, RosMessage};
use planar::{Pose2, OBJECT_WORKSPACE};
use std::path::Path;

/// What the figure needs of a run.
#[derive(Debug, Clone, Default)]
pub struct Episode {
    /// The object's contour (object frame).
    pub contour: Vec<[f64; 2]>,
    /// Each push: the pose it started from, its contact point and direction (world), its length,
    /// and the pose it ended at.
    pub pushes: Vec<(Pose2, [f64; 2], f64, f64, Pose2)>,
}

impl Episode {
    pub fn from_bag(bag: &Path) -> Result<Episode> {
        let r = BagReader::open(bag)?;
        let id = |topic: &str, ty: &str| {
            r.channels()
                .find(|c| c.topic == topic && c.type_name == ty)
                .map(|c| c.id)
        };
        let (contour_ch, results_ch) = (
            id("/surface/contour", PolygonStamped::TYPE_NAME),
            id("/push/result", PushResult::TYPE_NAME),
        );
        let mut e = Episode::default();
        for m in r.messages() {
            if Some(m.channel_id) == contour_ch && e.contour.is_empty() {
                let c: PolygonStamped = cdr::from_cdr(m.data).map_err(|cause| Error::Decode {
                    what: "/surface/contour".to_string(),
                    cause,
                })?;
                e.contour = c
                    .polygon
                    .points
                    .iter()
                    .map(|p| [p.x as f64, p.y as f64])
                    .collect();
            }
            if Some(m.channel_id) == results_ch {
                let p: PushResult = cdr::from_cdr(m.data).map_err(|cause| Error::Decode {
                    what: "/push/result".to_string(),
                    cause,
                })?;
                // The grounded pushes that ran (panda_sim's answers), not the sampler's refusals.
                if p.outcome != PushResult::OUTCOME_REFUSED && p.command.source == "mppi" {
                    let c = &p.command;
                    e.pushes.push((
                        Pose2::from(&p.pose_before),
                        [c.contact_point.x, c.contact_point.y],
                        c.direction,
                        c.length_m,
                        Pose2::from(&p.pose_after),
                    ));
                }
            }
        }
        Ok(e)
    }
}

/// What the figure's title says of the run.
#[derive(Debug, Clone, Default)]
pub struct Caption {
    pub object: String,
    pub outcome: String,
    pub pushes: u32,
    pub position_error_m: f64,
    pub angle_error_rad: f64,
}

/// The table region drawn (m): x from X0 to X1, y from Y0 to Y1.
const X0: f64 = 0.15;
const X1: f64 = 0.95;
const Y0: f64 = -0.5;
const Y1: f64 = 0.5;
/// Pixels per metre.
const SCALE: f32 = 800.0;
const LEFT: f32 = 70.0;
const TOP: f32 = 70.0;
const LEGEND_W: f32 = 230.0;

/// The plot: seen from above with the robot at the bottom, world x up the image and y to the
/// left (the horizontal axis is -y).
fn axes() -> Axes {
    let (w, h) = (((Y1 - Y0) as f32) * SCALE, ((X1 - X0) as f32) * SCALE);
    Axes {
        px: [LEFT, TOP, LEFT + w, TOP + h],
        x: [-Y1, -Y0],
        y: [X0, X1],
    }
}

/// World (x, y) to pixels.
fn px(p: [f64; 2]) -> (f32, f32) {
    axes().to_px(-p[1], p[0])
}

fn outline(c: &mut Canvas, pts: &[[f64; 2]], color: Rgb<u8>) {
    for i in 0..pts.len() {
        c.line(px(pts[i]), px(pts[(i + 1) % pts.len()]), color);
    }
}

pub fn draw(e: &Episode, goal: &Pose2, caption: &Caption) -> RgbImage {
    let ax = axes();
    let mut c = Canvas::new(
        (ax.px[2] + LEGEND_W + 20.0) as u32,
        (ax.px[3] + 60.0) as u32,
    );
    let title = format!(
        "{}: {} after {} pushes; final error {:.1} mm, {:.3} rad",
        caption.object,
        caption.outcome,
        caption.pushes,
        caption.position_error_m * 1e3,
        caption.angle_error_rad.abs()
    );
    c.text(LEFT, 12.0, 22.0, &title, BLACK);
    c.text(
        LEFT,
        40.0,
        14.0,
        "seen from above, the robot's base at (0, 0) below; world frame, metres",
        GREY,
    );
    // The horizontal axis is -y: its ticks are labelled with y.
    let metres = |v: f64| format!("{:.1}", v + 0.0);
    ax.draw(&mut c, 0.1, 0.1, &|v| metres(-v), &metres, true);
    c.text_centred(
        (ax.px[0] + ax.px[2]) / 2.0,
        ax.px[3] + 26.0,
        14.0,
        "y (m), positive to the left",
        BLACK,
    );
    c.text(4.0, TOP - 22.0, 14.0, "x (m)", BLACK);
    let ws = OBJECT_WORKSPACE;
    let (a, b) = (px([ws.x[1], ws.y[1]]), px([ws.x[0], ws.y[0]]));
    c.rect(a.0, a.1, b.0, b.1, GREY);
    c.text(a.0 + 4.0, a.1 + 2.0, 12.0, "object workspace", GREY);
    let at = |pose: &Pose2| {
        e.contour
            .iter()
            .map(|p| pose.transform_point(*p))
            .collect::<Vec<_>>()
    };
    let n = e.pushes.len().max(1) as f32;
    for (k, (before, ..)) in e.pushes.iter().enumerate() {
        let g = (200.0 - 140.0 * k as f32 / n) as u8;
        outline(
            &mut c,
            &at(before),
            if k == 0 { BLACK } else { Rgb([g, g, g]) },
        );
    }
    if let Some((.., last)) = e.pushes.last() {
        outline(&mut c, &at(last), BLUE);
    }
    outline(&mut c, &at(goal), GREEN);
    c.dot(px([goal.x, goal.y]), 3, GREEN);
    for (k, (_, contact, dir, len, _)) in e.pushes.iter().enumerate() {
        let end = [contact[0] + len * dir.cos(), contact[1] + len * dir.sin()];
        c.arrow(px(*contact), px(end), 8.0, RED);
        c.dot(px(*contact), 2, RED);
        // The push's number, behind its contact point.
        let back = [
            contact[0] - 0.015 * dir.cos(),
            contact[1] - 0.015 * dir.sin(),
        ];
        let (u, v) = px(back);
        c.text(u - 5.0, v - 7.0, 12.0, &format!("{}", k + 1), RED);
    }
    // Scale: 10 cm.
    let (sx, sy) = (ax.px[0] + 20.0, ax.px[3] - 20.0);
    c.thick_line((sx, sy), (sx + 0.1 * SCALE, sy), 3.0, BLACK);
    c.text(sx, sy - 20.0, 13.0, "10 cm", BLACK);
    // Legend.
    let (lx, mut ly) = (ax.px[2] + 20.0, TOP);
    let mut entry = |c: &mut Canvas, colour: Rgb<u8>, what: &str, arrow: bool| {
        if arrow {
            c.arrow((lx, ly + 8.0), (lx + 30.0, ly + 8.0), 7.0, colour);
        } else {
            c.thick_line((lx, ly + 8.0), (lx + 30.0, ly + 8.0), 2.0, colour);
        }
        c.text(lx + 40.0, ly, 14.0, what, BLACK);
        ly += 24.0;
    };
    entry(&mut c, BLACK, "start (the NeRF contour)", false);
    entry(&mut c, GREY, "before each push", false);
    entry(&mut c, BLUE, "final pose", false);
    entry(&mut c, GREEN, "goal", false);
    entry(&mut c, RED, "push n: contact, direction,", true);
    c.text(lx + 40.0, ly - 4.0, 14.0, "length", BLACK);
    c.img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_and_the_pushes_are_where_the_run_put_them() {
        let square = vec![[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]];
        let e = Episode {
            contour: square,
            pushes: vec![(
                Pose2::new(0.5, 0.0, 0.0),
                [0.45, 0.0],
                0.0,
                0.05,
                Pose2::new(0.54, 0.0, 0.0),
            )],
        };
        let img = draw(
            &e,
            &Pose2::new(0.65, 0.1, 0.0),
            &Caption {
                object: "cube".into(),
                outcome: "SUCCEEDED".into(),
                pushes: 1,
                ..Caption::default()
            },
        );
        let at = |p: [f64; 2]| {
            let (u, v) = px(p);
            img.get_pixel(u as u32, v as u32).0
        };
        assert_eq!(at([0.65, 0.1]), [0, 170, 0], "the goal's centre");
        assert_eq!(at([0.6, 0.1]), [0, 170, 0], "the goal contour's near edge");
        assert_eq!(at([0.47, 0.0]), [220, 30, 30], "the push arrow");
        assert_eq!(at([0.59, 0.02]), [30, 90, 200], "the last pose's contour");
        assert_eq!(at([0.33, -0.27]), [255, 255, 255]);
        // The title, the tick labels and the legend are drawn: dark pixels above and right of
        // the plot.
        let dark = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (x0..x1)
                .flat_map(|x| (y0..y1).map(move |y| (x, y)))
                .filter(|&(x, y)| img.get_pixel(x, y).0[0] < 100)
                .count()
        };
        assert!(dark(0, img.width(), 0, TOP as u32 - 30) > 200, "no title");
        assert!(
            dark(
                axes().px[2] as u32 + 10,
                img.width(),
                TOP as u32,
                TOP as u32 + 150
            ) > 200,
            "no legend"
        );
    }
}
