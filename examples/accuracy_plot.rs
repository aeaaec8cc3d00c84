//! The plot of benches/accuracy.py: CPU time against error, one panel per deck, one series
//! per swept parameter (the base point, the deck's own settings, is on every series),
//! seed runs as grey crosses (the run-to-run scatter), LIGGGHTS as a black triangle.
//! Log-log; an error of exactly 0 is drawn on the panel's bottom edge.
//!
//!   accuracy_plot POINTS.csv OUT.png
//!
//! POINTS.csv columns: case,unit,series,label,cpu_s,error,value (written by accuracy.py).
//! Drawn with plotters and the DejaVu font the crate bundles (no matplotlib or gnuplot here).

use plotters::prelude::*;

const FONT: &str = "sans-serif";

#[derive(Clone)]
struct Pt {
    series: String,
    label: String,
    cpu: f64,
    err: Option<f64>,
    /// The swept parameter's value (dt fraction, k_n or skin): the order along a series.
    param: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 {
        eprintln!("usage: accuracy_plot POINTS.csv OUT.png");
        std::process::exit(2);
    }
    let text = std::fs::read_to_string(&args[0]).expect("read points");
    // case -> (unit, points), in file order.
    let mut cases: Vec<(String, String, Vec<Pt>)> = Vec::new();
    for line in text.lines().skip(1) {
        let f = split_csv(line);
        if f.len() < 7 {
            continue;
        }
        let pt = Pt {
            series: f[2].clone(),
            label: f[3].clone(),
            cpu: f[4].parse().unwrap_or(f64::NAN),
            err: f[5].parse().ok(),
            param: f.get(7).and_then(|v| v.parse().ok()).unwrap_or(0.0),
        };
        match cases.iter_mut().find(|c| c.0 == f[0]) {
            Some(c) => c.2.push(pt),
            None => cases.push((f[0].clone(), f[1].clone(), vec![pt])),
        }
    }
    plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "font")
        .unwrap();
    let n = cases.len().max(1) as u32;
    let root = BitMapBackend::new(&args[1], (560 * n, 560)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let (top, body) = root.split_vertically(40);
    top.draw(&Text::new(
        "CPU time (1 thread) against |error| relative to a converged reference run",
        (20, 10),
        (FONT, 18).into_font(),
    ))
    .unwrap();
    let panels = body.split_evenly((1, n as usize));
    for ((case, unit, pts), area) in cases.iter().zip(panels.iter()) {
        draw_panel(area, case, unit, pts);
    }
    root.present().unwrap();
}

/// The deck's own dt fraction, from the base point's label ("t_n/20, ...").
fn base_dt(pts: &[&Pt]) -> f64 {
    pts.iter()
        .find(|p| p.series == "base")
        .and_then(|p| p.label.strip_prefix("t_n/"))
        .and_then(|s| s.split(',').next())
        .and_then(|k| k.trim().parse::<f64>().ok())
        .map(|k| 1.0 / k)
        .unwrap_or(0.05)
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    case: &str,
    unit: &str,
    pts: &[Pt],
) {
    let pts: Vec<&Pt> = pts
        .iter()
        .filter(|p| p.cpu.is_finite() && p.cpu > 0.0 && p.err.is_some() && p.series != "reference")
        .collect();
    let pos: Vec<f64> = pts
        .iter()
        .filter_map(|p| p.err)
        .filter(|&e| e > 0.0)
        .collect();
    let emin = pos.iter().copied().fold(f64::INFINITY, f64::min);
    let emax = pos.iter().copied().fold(0.0, f64::max);
    let (emin, emax) = if pos.is_empty() {
        (1e-6, 1.0)
    } else {
        (emin, emax)
    };
    let floor = emin / 3.0;
    let y = |e: f64| if e > 0.0 { e } else { floor };
    let cmin = pts.iter().map(|p| p.cpu).fold(f64::INFINITY, f64::min);
    let cmax = pts.iter().map(|p| p.cpu).fold(0.0, f64::max);
    let (cmin, cmax) = if cmin.is_finite() {
        (cmin / 1.5, cmax * 1.5)
    } else {
        (0.1, 10.0)
    };
    let u = if unit.is_empty() {
        "[-]".to_string()
    } else {
        format!("[{unit}]")
    };
    let mut chart = ChartBuilder::on(area)
        .caption(case, (FONT, 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (cmin..cmax).log_scale(),
            (floor / 1.5..emax * 60.0).log_scale(),
        )
        .unwrap();
    chart
        .configure_mesh()
        .x_desc("CPU time [s]")
        .y_desc(format!("|error| {u}"))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .x_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else if *v >= 1.0 {
                format!("{v:.1}")
            } else {
                format!("{v:.2}")
            }
        })
        .draw()
        .unwrap();
    let base = pts.iter().find(|p| p.series == "base").copied();
    let styles: [(&str, RGBColor); 3] = [("dt", BLUE), ("kn", RED), ("skin", RGBColor(0, 150, 0))];
    let base_param = |name: &str| -> f64 {
        // The base point's value of each swept parameter, from the series' labels' neighbours:
        // accuracy.py writes it in the base row's `param` only for its own series, so take it
        // from the deck settings shared by all series: dt fraction, k_n, skin.
        match name {
            "dt" => base_dt(pts.as_slice()),
            "kn" => 1e5,
            _ => 0.5e-3,
        }
    };
    for (name, color) in styles {
        let mut line: Vec<Pt> = pts
            .iter()
            .filter(|p| p.series == name)
            .map(|p| (*p).clone())
            .collect();
        if let Some(b) = base {
            line.push(Pt {
                param: base_param(name),
                ..b.clone()
            });
        }
        line.sort_by(|a, b| a.param.total_cmp(&b.param));
        let xy: Vec<(f64, f64)> = line.iter().map(|p| (p.cpu, y(p.err.unwrap()))).collect();
        chart
            .draw_series(LineSeries::new(xy.clone(), color.stroke_width(2)))
            .unwrap()
            .label(match name {
                "dt" => "time step (t_n/k)",
                "kn" => "normal stiffness k_n",
                _ => "neighbour skin",
            })
            .legend(move |(x, yy)| {
                PathElement::new(vec![(x, yy), (x + 20, yy)], color.stroke_width(2))
            });
        chart
            .draw_series(xy.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .unwrap();
        for p in line.iter().filter(|p| p.series == name) {
            chart
                .draw_series(std::iter::once(Text::new(
                    p.label.clone(),
                    (p.cpu * 1.04, y(p.err.unwrap()) * 1.08),
                    (FONT, 12).into_font().color(&color),
                )))
                .unwrap();
        }
    }
    if let Some(b) = base {
        chart
            .draw_series(std::iter::once(Circle::new(
                (b.cpu, y(b.err.unwrap())),
                7,
                BLACK.stroke_width(2),
            )))
            .unwrap()
            .label(format!("deck's settings: {}", b.label))
            .legend(|(x, yy)| Circle::new((x + 10, yy), 5, BLACK.stroke_width(2)));
    }
    let seeds: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.series == "seed")
        .map(|p| (p.cpu, y(p.err.unwrap())))
        .collect();
    if !seeds.is_empty() {
        chart
            .draw_series(
                seeds
                    .iter()
                    .map(|&p| Cross::new(p, 6, RGBColor(120, 120, 120).stroke_width(2))),
            )
            .unwrap()
            .label("other seed, deck's settings (scatter)")
            .legend(|(x, yy)| Cross::new((x + 10, yy), 5, RGBColor(120, 120, 120).stroke_width(2)));
    }
    let lig: Vec<&Pt> = pts
        .iter()
        .filter(|p| p.series == "LIGGGHTS")
        .copied()
        .collect();
    if !lig.is_empty() {
        chart
            .draw_series(
                lig.iter()
                    .map(|p| TriangleMarker::new((p.cpu, y(p.err.unwrap())), 8, BLACK.filled())),
            )
            .unwrap()
            .label("LIGGGHTS")
            .legend(|(x, yy)| TriangleMarker::new((x + 10, yy), 6, BLACK.filled()));
        for p in &lig {
            chart
                .draw_series(std::iter::once(Text::new(
                    p.label.clone(),
                    (p.cpu * 1.04, y(p.err.unwrap()) / 1.35),
                    (FONT, 11).into_font(),
                )))
                .unwrap();
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 12))
        .draw()
        .unwrap();
}
