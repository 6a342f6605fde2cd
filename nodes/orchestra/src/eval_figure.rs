//! `nerfpush eval --png`: per object the success rate with its 95 % interval, each planner's
//! evaluation side by side (learned beside oracle) and the report's own figure marked where it
//! has one; below, per object, the failed trials' final poses against their goals.
use crate::eval_report::{wilson_95, EvalReport, PoseJson};
use crate::figure::{Axes, Canvas, BLACK, BLUE, GREEN, GREY, ORANGE};
use crate::{Error, Result};
use image::{Rgb, RgbImage};
use planar::OBJECT_WORKSPACE;

const W: u32 = 1400;
const TOP_H: f32 = 470.0;
const POSE_H: f32 = 520.0;

fn colour(planner: &str) -> Rgb<u8> {
    match planner {
        "learned" => BLUE,
        "oracle" => ORANGE,
        _ => GREY,
    }
}

/// The objects of all the reports, in the order they first appear.
fn objects(reports: &[&EvalReport]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in reports {
        for o in r.objects.keys() {
            if !out.contains(o) {
                out.push(o.clone());
            }
        }
    }
    out
}

#[derive(clap::Args, Debug)]
pub struct FigureArgs {
    /// The PNG to write.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Evaluations' JSON files (`nerfpush eval --json`).
    #[arg(required = true)]
    pub reports: Vec<std::path::PathBuf>,
}

/// Reads evaluations' JSON files.
pub fn read(paths: &[std::path::PathBuf]) -> Result<Vec<EvalReport>> {
    paths
        .iter()
        .map(|p| {
            std::fs::read_to_string(p)
                .map_err(Error::from)
                .and_then(|t| Ok(serde_json::from_str(&t)?))
                .map_err(|cause| Error::NotEvaluation {
                    path: p.clone(),
                    cause: Box::new(cause),
                })
        })
        .collect()
}

/// One report per planner, in the order they first come: an evaluation split into runs (objects
/// evaluated apart, the same seed) draws as one.
pub fn merged(reports: &[EvalReport]) -> Vec<EvalReport> {
    let mut out: Vec<EvalReport> = Vec::new();
    for r in reports {
        match out.iter_mut().find(|m| m.planner == r.planner) {
            Some(m) => {
                m.objects.extend(r.objects.clone());
                m.wall_s += r.wall_s;
            }
            None => out.push(r.clone()),
        }
    }
    out
}

pub fn run(a: FigureArgs) -> Result<()> {
    let all = merged(&read(&a.reports)?);
    draw(&all.iter().collect::<Vec<_>>())
        .save(&a.out)
        .map_err(|cause| Error::Png {
            path: a.out.clone(),
            cause,
        })?;
    println!("figure: {}", a.out.display());
    Ok(())
}

pub fn draw(reports: &[&EvalReport]) -> RgbImage {
    let objs = objects(reports);
    let mut c = Canvas::new(W, (TOP_H + POSE_H) as u32 + 20);
    let seeds: Vec<String> = reports
        .iter()
        .map(|r| {
            format!(
                "{} seed {}, {} pushes at most",
                r.planner, r.seed, r.max_pushes
            )
        })
        .collect();
    c.text(
        20.0,
        12.0,
        22.0,
        "nerfpush eval: goals reached per object, with 95 % Wilson intervals",
        BLACK,
    );
    c.text(20.0, 40.0, 15.0, &seeds.join("; "), GREY);

    // Success rates.
    let ax = Axes {
        px: [90.0, 80.0, W as f32 - 260.0, TOP_H - 60.0],
        x: [0.0, objs.len().max(1) as f64],
        y: [0.0, 1.0],
    };
    ax.draw(
        &mut c,
        10.0,
        0.2,
        &|_| String::new(),
        &|v| format!("{:.0} %", v * 100.0),
        true,
    );
    c.text(
        ax.px[0] - 70.0,
        ax.px[1] - 24.0,
        14.0,
        "goals reached",
        BLACK,
    );
    let n = reports.len().max(1) as f64;
    let width = 0.7 / (n + 1.0);
    for (i, o) in objs.iter().enumerate() {
        let (cx, _) = ax.to_px(i as f64 + 0.5, 0.0);
        c.text_centred(cx, ax.px[3] + 8.0, 16.0, o, BLACK);
        for (j, r) in reports.iter().enumerate() {
            let Some(rep) = r.objects.get(o) else {
                continue;
            };
            let x0 = i as f64 + 0.15 + j as f64 * width;
            let (l, top) = ax.to_px(x0, rep.success_rate);
            let (rr, bottom) = ax.to_px(x0 + width * 0.9, 0.0);
            c.filled_rect(l, top, rr, bottom, colour(&r.planner));
            whisker(&mut c, &ax, x0 + width * 0.45, rep.success_interval_95);
            c.text_centred(
                (l + rr) / 2.0,
                ax.to_px(0.0, rep.success_interval_95[1]).1 - 20.0,
                13.0,
                &format!("{}/{}", rep.successes, rep.finished),
                BLACK,
            );
        }
        // The report's own figure, where it has one, as a diamond with its interval.
        if let Some(reference) = reports
            .iter()
            .find_map(|r| r.objects.get(o).and_then(|x| x.reference.clone()))
        {
            let x = i as f64 + 0.15 + n * width + width * 0.45;
            let p = reference.successes as f64 / reference.trials as f64;
            whisker(
                &mut c,
                &ax,
                x,
                wilson_95(reference.successes as usize, reference.trials as usize),
            );
            diamond(&mut c, ax.to_px(x, p), 7.0, BLACK);
            c.text_centred(
                ax.to_px(x, 0.0).0,
                ax.to_px(0.0, p).1 + 10.0,
                12.0,
                &format!("report {}/{}", reference.successes, reference.trials),
                BLACK,
            );
        }
    }
    // Legend.
    let lx = W as f32 - 240.0;
    let mut ly = ax.px[1];
    for r in reports {
        c.filled_rect(lx, ly, lx + 18.0, ly + 14.0, colour(&r.planner));
        c.text(
            lx + 26.0,
            ly - 2.0,
            15.0,
            &format!("{} planner", r.planner),
            BLACK,
        );
        ly += 24.0;
    }
    diamond(&mut c, (lx + 9.0, ly + 7.0), 7.0, BLACK);
    c.text(lx + 26.0, ly - 2.0, 15.0, "the report's figure", BLACK);
    ly += 24.0;
    c.line((lx + 9.0, ly), (lx + 9.0, ly + 16.0), BLACK);
    c.text(lx + 26.0, ly, 15.0, "95 % interval", BLACK);

    // Failed trials: final pose (planner's colour) against the goal (green), in the workspace.
    let y0 = TOP_H + 10.0;
    c.text(20.0, y0, 20.0, "Failed trials: where each ended (dot and heading, planner's colour) and its goal (green), metres", BLACK);
    let cols = objs.len().max(1) as f32;
    let cell = (W as f32 - 60.0) / cols;
    for (i, o) in objs.iter().enumerate() {
        // Seen from above with the robot at the bottom: world x up the page, y to the left.
        let left = 60.0 + i as f32 * cell;
        let ws = OBJECT_WORKSPACE;
        let h = POSE_H - 110.0;
        let w = h * ((ws.y[1] - ws.y[0]) / (ws.x[1] - ws.x[0])) as f32;
        let ax = Axes {
            px: [
                left + 10.0,
                y0 + 70.0,
                left + 10.0 + w.min(cell - 40.0),
                y0 + 70.0 + h,
            ],
            x: [-ws.y[1], -ws.y[0]],
            y: [ws.x[0], ws.x[1]],
        };
        // The horizontal axis is -y: its ticks are labelled with y.
        ax.draw(
            &mut c,
            0.1,
            0.1,
            &|v| format!("{:.1}", -v + 0.0),
            &|v| format!("{:.1}", v + 0.0),
            false,
        );
        let failed: Vec<String> = reports
            .iter()
            .filter_map(|r| {
                r.objects
                    .get(o)
                    .map(|x| format!("{} {}", x.finished - x.successes, r.planner))
            })
            .collect();
        c.text(
            left + 10.0,
            y0 + 30.0,
            16.0,
            &format!("{o}: {} failed", failed.join(", ")),
            BLACK,
        );
        c.text(
            left + 10.0,
            y0 + 50.0,
            12.0,
            "from above: x (m) up, y (m) to the left",
            GREY,
        );
        // A pose off the panel (an object pushed out of the workspace) is drawn at its edge.
        let at = |p: &PoseJson| {
            let (u, v) = ax.to_px(-p.y, p.x);
            (u.clamp(ax.px[0], ax.px[2]), v.clamp(ax.px[1], ax.px[3]))
        };
        let heading = |c: &mut Canvas, p: &PoseJson, colour: Rgb<u8>| {
            let a = at(p);
            let len = 0.03;
            let b = ax.to_px(-(p.y + len * p.theta.sin()), p.x + len * p.theta.cos());
            c.thick_line(a, b, 2.0, colour);
            c.dot(a, 3, colour);
        };
        for r in reports {
            let Some(rep) = r.objects.get(o) else {
                continue;
            };
            for t in rep.runs.iter().filter(|t| !t.success) {
                c.line(at(&t.goal), at(&t.final_pose), GREY);
                heading(&mut c, &t.goal, GREEN);
                heading(&mut c, &t.final_pose, colour(&r.planner));
            }
        }
    }
    c.img
}

fn whisker(c: &mut Canvas, ax: &Axes, x: f64, [lo, hi]: [f64; 2]) {
    let (u, a) = ax.to_px(x, lo);
    let (_, b) = ax.to_px(x, hi);
    c.thick_line((u, a), (u, b), 2.0, BLACK);
    c.thick_line((u - 6.0, a), (u + 6.0, a), 2.0, BLACK);
    c.thick_line((u - 6.0, b), (u + 6.0, b), 2.0, BLACK);
}

fn diamond(c: &mut Canvas, (x, y): (f32, f32), r: f32, colour: Rgb<u8>) {
    for k in 0..=(r as i32) {
        let d = r - k as f32;
        c.line((x - d, y - k as f32), (x + d, y - k as f32), colour);
        c.line((x - d, y + k as f32), (x + d, y + k as f32), colour);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval_report::{ObjectReport, Trial};

    fn report(planner: &str, successes: usize) -> EvalReport {
        let pose = |x, y, theta| PoseJson { x, y, theta };
        let runs = (0..10)
            .map(|k| Trial {
                trial: k,
                start: pose(0.5, 0.0, 0.0),
                goal: pose(0.6, 0.1, 0.5),
                state: String::new(),
                reason: String::new(),
                success: k < successes,
                failure: None,
                pushes: 3,
                final_pose: if k < successes {
                    pose(0.6, 0.1, 0.5)
                } else if planner == "learned" {
                    pose(0.45, -0.2, 0.0)
                } else {
                    pose(0.7, 0.2, 1.0)
                },
                final_pos_err_m: 0.0,
                final_ang_err_rad: 0.0,
                push_log: Vec::new(),
                wall_s: 0.0,
            })
            .collect::<Vec<_>>();
        let mut o = ObjectReport::new("link6", 10);
        for t in runs {
            o.add(t);
        }
        EvalReport {
            seed: 1,
            max_pushes: 30,
            planner: planner.into(),
            jobs: 1,
            objects: [("link6".to_string(), o)].into(),
            wall_s: 0.0,
        }
    }

    #[test]
    fn bars_stand_at_the_rate_and_failures_where_they_ended() {
        let (learned, oracle) = (report("learned", 5), report("oracle", 9));
        let img = draw(&[&learned, &oracle]);
        let ax = Axes {
            px: [90.0, 80.0, W as f32 - 260.0, TOP_H - 60.0],
            x: [0.0, 1.0],
            y: [0.0, 1.0],
        };
        let n = 2.0;
        let width = 0.7 / (n + 1.0);
        let at = |x: f64, y: f64| {
            let (u, v) = ax.to_px(x, y);
            img.get_pixel(u as u32, v as u32).0
        };
        // The learned bar reaches 50 %, the oracle's 90 %.
        assert_eq!(at(0.15 + width * 0.2, 0.45), BLUE.0);
        assert_eq!(at(0.15 + width * 0.2, 0.55), [255, 255, 255]);
        assert_eq!(at(0.15 + width * 1.2, 0.85), ORANGE.0);
        // The failed trials' final poses are drawn in the pose panel in their planner's colour.
        let count = |c: Rgb<u8>| {
            img.pixels()
                .skip((W * (TOP_H as u32 + 60)) as usize)
                .filter(|p| **p == c)
                .count()
        };
        assert!(
            count(BLUE) > 10 && count(ORANGE) > 5 && count(GREEN) > 10,
            "{} {} {}",
            count(BLUE),
            count(ORANGE),
            count(GREEN)
        );
    }

    #[test]
    fn runs_of_one_planner_merge_into_one() {
        let mut a = report("learned", 5);
        let mut b = report("learned", 7);
        let o = b.objects.remove("link6").unwrap();
        b.objects.insert("clamp".into(), o);
        a.wall_s = 1.0;
        b.wall_s = 2.0;
        let m = merged(&[a, report("oracle", 9), b]);
        assert_eq!(
            m.iter().map(|r| r.planner.as_str()).collect::<Vec<_>>(),
            ["learned", "oracle"]
        );
        assert_eq!(m[0].objects.keys().collect::<Vec<_>>(), ["clamp", "link6"]);
        assert_eq!(
            (
                m[0].objects["link6"].successes,
                m[0].objects["clamp"].successes,
                m[0].wall_s
            ),
            (5, 7, 3.0)
        );
    }
}
