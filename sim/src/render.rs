//! A picture of a run, like the paper's Figure 14: the corridor and its walls, the boxes (moving
//! ones at a few instants, older ones fainter), the planner paths, the driven path coloured by
//! FSM state and the footprint every second, at equal scale on both axes.
//!
//! Drawn with plotters' SVG backend into a string; text is written as SVG `<text>` (no font is
//! loaded), so no system fonts are needed.

use msgs::{NavState, Point2};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::geom::Rect;
use crate::scenario::{Motion, Scenario};
use crate::trace::Trace;
use crate::world::GOAL_TOLERANCE_M;

/// Width of the plotting area, px.
const PLOT_W_PX: f64 = 1500.0;
/// Space around the map, m.
const PAD_M: f64 = 0.6;
const MARGIN_PX: u32 = 10;
const X_LABELS_PX: u32 = 36;
const Y_LABELS_PX: u32 = 48;
const TITLE_PX: u32 = 30;
const LEGEND_PX: u32 = 34;
/// At most this many planner paths are drawn (evenly picked), to keep the file small.
const MAX_PATHS: usize = 150;

/// The colour of a state on the driven path.
fn state_colour(s: NavState) -> RGBColor {
    match s {
        NavState::Idle => RGBColor(127, 127, 127),
        NavState::Rotate => RGBColor(148, 103, 189),
        NavState::Move => RGBColor(31, 119, 180),
        NavState::Avoid => RGBColor(255, 127, 14),
        NavState::Stop => RGBColor(214, 39, 40),
        NavState::Arrived => RGBColor(44, 160, 44),
        NavState::Forks => RGBColor(140, 86, 75),
        NavState::Recover => RGBColor(227, 119, 194),
    }
}

const STATIC_BOX: RGBColor = RGBColor(110, 70, 50);
const MOVING_BOX: RGBColor = RGBColor(170, 40, 170);

/// The SVG picture of `trace` in `scenario`'s world.
///
/// Drawing into a string does not fail in practice; should plotters report an error anyway, the
/// SVG returned holds what was drawn and an XML comment saying what went wrong.
pub fn render_svg(scenario: &Scenario, trace: &Trace) -> String {
    let (lo, hi) = bounds(scenario, trace);
    render_with((lo, hi), "sim::render_svg", |root, ppm| {
        draw(root, scenario, trace, (lo, hi), ppm)
    })
}

/// An SVG of the map area `lo`–`hi` at equal scale on both axes, drawn by `draw` (given the
/// drawing area and the pixels per metre); a drawing error is kept as an XML comment naming
/// `what`.
fn render_with(
    (lo, hi): (Point2, Point2),
    what: &str,
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>, f64) -> Result<(), String>,
) -> String {
    let ppm = PLOT_W_PX / (hi.x - lo.x);
    let plot_h = ((hi.y - lo.y) * ppm).round() as u32;
    let w = PLOT_W_PX as u32 + 2 * MARGIN_PX + Y_LABELS_PX;
    let chart_h = plot_h + 2 * MARGIN_PX + X_LABELS_PX;
    let h = TITLE_PX + chart_h + LEGEND_PX;
    let mut svg = String::new();
    let result = {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw(&root, ppm).and_then(|_| root.present().map_err(|e| e.to_string()))
    };
    if let Err(e) = result {
        svg.push_str(&format!(
            "\n<!-- {what}: drawing failed: {} -->\n",
            e.replace("--", "- -")
        ));
    }
    svg
}

/// A drawing area of the SVG.
type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;

/// Splits the picture into title, chart and legend; writes `title`; draws the axes of `lo`–`hi`.
fn frame<'a, 'b>(
    root: &Area<'b>,
    title: &str,
    areas: &'a mut Option<(Area<'b>, Area<'b>)>,
    (lo, hi): (Point2, Point2),
) -> Result<(Chart<'a, 'b>, &'a Area<'b>), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (top, rest) = root.split_vertically(TITLE_PX);
    top.draw_text(
        title,
        &TextStyle::from(("sans-serif", 18).into_font()).color(&BLACK),
        (MARGIN_PX as i32 + Y_LABELS_PX as i32, 7),
    )
    .map_err(e)?;
    let (chart_area, legend) =
        areas.insert(rest.split_vertically(rest.dim_in_pixel().1 - LEGEND_PX));
    let mut chart = ChartBuilder::on(chart_area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABELS_PX)
        .y_label_area_size(Y_LABELS_PX)
        .build_cartesian_2d(lo.x..hi.x, lo.y..hi.y)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    Ok((chart, legend))
}

fn bounds(scenario: &Scenario, trace: &Trace) -> (Point2, Point2) {
    let geo = scenario.corridor.geometry();
    let mut pts: Vec<Point2> = geo.areas().concat();
    pts.push(scenario.start.position());
    pts.push(scenario.goal);
    pts.extend(
        trace
            .samples
            .iter()
            .flat_map(|s| scenario.robot.footprint(s.pose).corners()),
    );
    for o in &scenario.obstacles {
        match &o.motion {
            Motion::Static(_) => pts.extend(o.rect_at(0.0).corners()),
            Motion::Waypoints(w) => pts.extend(w.iter().flat_map(|p| o.rect_at(p.t_s).corners())),
        }
    }
    let finite = pts
        .into_iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite());
    let (mut lo, mut hi) = (
        Point2::new(f64::INFINITY, f64::INFINITY),
        Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for p in finite {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    if !(lo.x < hi.x && lo.y < hi.y) {
        return (Point2::new(-1.0, -1.0), Point2::new(1.0, 1.0));
    }
    (
        Point2::new(lo.x - PAD_M, lo.y - PAD_M),
        Point2::new(hi.x + PAD_M, hi.y + PAD_M),
    )
}

fn poly(r: &Rect) -> Vec<(f64, f64)> {
    r.corners().iter().map(|c| (c.x, c.y)).collect()
}

fn closed(r: &Rect) -> Vec<(f64, f64)> {
    let mut v = poly(r);
    v.push(v[0]);
    v
}

/// The times at which a moving box is drawn: its waypoints and a few instants of the run.
fn instants(waypoints: &[crate::scenario::Waypoint], t_end: f64) -> Vec<f64> {
    let mut t: Vec<f64> = waypoints
        .iter()
        .map(|w| w.t_s)
        .filter(|&t| t <= t_end.max(0.0))
        .collect();
    t.extend((0..=5).map(|k| t_end * k as f64 / 5.0));
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() < 0.25);
    t
}

fn draw(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    scenario: &Scenario,
    trace: &Trace,
    (lo, hi): (Point2, Point2),
    ppm: f64,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let t_end = trace.samples.last().map_or(0.0, |s| s.t_s);
    let mut areas = None;
    let (mut chart, legend) = frame(
        root,
        &format!("{} — {:.1} s", scenario.name, t_end),
        &mut areas,
        (lo, hi),
    )?;
    draw_corridor(&mut chart, scenario)?;

    // Boxes.
    for o in &scenario.obstacles {
        match &o.motion {
            Motion::Static(_) => {
                let r = o.rect_at(0.0);
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly(&r),
                        STATIC_BOX.mix(0.85).filled(),
                    )))
                    .map_err(e)?;
            }
            Motion::Waypoints(w) => {
                let times = instants(w, t_end);
                let n = times.len().max(1) as f64;
                for (k, &t) in times.iter().enumerate() {
                    let alpha = 0.12 + 0.5 * (k as f64 + 1.0) / n;
                    let r = o.rect_at(t);
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly(&r),
                            MOVING_BOX.mix(alpha).filled(),
                        )))
                        .map_err(e)?;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            closed(&r),
                            MOVING_BOX.mix(alpha + 0.2).stroke_width(1),
                        )))
                        .map_err(e)?;
                }
            }
        }
    }

    // Planner paths.
    let stride = trace.paths.len().div_ceil(MAX_PATHS).max(1);
    for p in trace.paths.iter().step_by(stride) {
        let pts: Vec<(f64, f64)> = p.points.iter().map(|q| (q.x, q.y)).collect();
        chart
            .draw_series(LineSeries::new(pts, BLACK.mix(0.35).stroke_width(1)))
            .map_err(e)?;
    }

    // Footprint every second, then the driven path by state on top.
    let mut next_t = 0.0;
    for s in &trace.samples {
        if s.t_s + 1e-9 >= next_t {
            let r = scenario.robot.footprint(s.pose);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    closed(&r),
                    state_colour(s.state).mix(0.6).stroke_width(1),
                )))
                .map_err(e)?;
            next_t = s.t_s.floor() + 1.0;
        }
    }
    let mut i = 0;
    while i + 1 < trace.samples.len() {
        let state = trace.samples[i].state;
        let mut j = i + 1;
        while j + 1 < trace.samples.len() && trace.samples[j].state == state {
            j += 1;
        }
        let pts: Vec<(f64, f64)> = trace.samples[i..=j]
            .iter()
            .map(|s| (s.pose.x, s.pose.y))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, state_colour(state).stroke_width(3)))
            .map_err(e)?;
        i = j;
    }

    // Start (with its heading) and goal (with its tolerance).
    let s = scenario.start;
    let tip = (s.x + 0.6 * s.yaw.cos(), s.y + 0.6 * s.yaw.sin());
    chart
        .draw_series(std::iter::once(Circle::new((s.x, s.y), 4, BLACK.filled())))
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(s.x, s.y), tip],
            BLACK.stroke_width(2),
        )))
        .map_err(e)?;
    let g = scenario.goal;
    let r_px = (GOAL_TOLERANCE_M * ppm).round().max(2.0) as i32;
    chart
        .draw_series(std::iter::once(Circle::new(
            (g.x, g.y),
            r_px,
            state_colour(NavState::Arrived).stroke_width(2),
        )))
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(Circle::new(
            (g.x, g.y),
            3,
            state_colour(NavState::Arrived).filled(),
        )))
        .map_err(e)?;

    draw_legend(legend, scenario, trace).map_err(e)?;
    Ok(())
}

fn draw_legend(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    scenario: &Scenario,
    trace: &Trace,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let font = TextStyle::from(("sans-serif", 13).into_font()).color(&BLACK);
    let mut x = (MARGIN_PX + Y_LABELS_PX) as i32;
    let y = 10;
    let mut entry = |label: &str,
                     style: ShapeStyle,
                     line: bool|
     -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
        if line {
            area.draw(&PathElement::new(vec![(x, y + 7), (x + 22, y + 7)], style))?;
        } else {
            area.draw(&Rectangle::new([(x, y), (x + 22, y + 14)], style))?;
        }
        area.draw_text(label, &font, (x + 28, y))?;
        x += 36 + 8 * label.len() as i32;
        Ok(())
    };
    let mut states: Vec<NavState> = trace.samples.iter().map(|s| s.state).collect();
    states.sort_by_key(|s| *s as u32);
    states.dedup();
    for s in states {
        entry(s.name(), state_colour(s).stroke_width(3), true)?;
    }
    if !trace.paths.is_empty() {
        entry("planner path", BLACK.mix(0.5).stroke_width(1), true)?;
    }
    if scenario.obstacles.iter().any(|o| !o.is_dynamic()) {
        entry("box", STATIC_BOX.mix(0.85).filled(), false)?;
    }
    if scenario.obstacles.iter().any(|o| o.is_dynamic()) {
        entry(
            "moving box (older: fainter)",
            MOVING_BOX.mix(0.5).filled(),
            false,
        )?;
    }
    entry("footprint every 1 s", BLACK.mix(0.6).stroke_width(1), true)?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The corridor: band, centre line, walls (dashed when virtual).
fn draw_corridor(chart: &mut Chart<'_, '_>, scenario: &Scenario) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let geo = scenario.corridor.geometry();
    for area in geo.areas() {
        let band: Vec<(f64, f64)> = area.iter().map(|p| (p.x, p.y)).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                RGBColor(236, 236, 236).filled(),
            )))
            .map_err(e)?;
    }
    let centre: Vec<(f64, f64)> = geo.centre().iter().map(|p| (p.x, p.y)).collect();
    chart
        .draw_series(DashedLineSeries::new(
            centre,
            8,
            6,
            RGBColor(160, 160, 160).stroke_width(1),
        ))
        .map_err(e)?;
    for wall in geo.wall_segments() {
        let pts: Vec<(f64, f64)> = vec![(wall.a.x, wall.a.y), (wall.b.x, wall.b.y)];
        if scenario.walls {
            chart
                .draw_series(LineSeries::new(pts, BLACK.stroke_width(3)))
                .map_err(e)?;
        } else {
            chart
                .draw_series(DashedLineSeries::new(pts, 10, 6, BLACK.stroke_width(2)))
                .map_err(e)?;
        }
    }

    Ok(())
}

/// The colour of forklift `k` in a fleet's picture.
fn fleet_colour(k: usize) -> RGBColor {
    const P: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
    ];
    P[k % P.len()]
}

/// The SVG picture of a fleet sharing one world: the corridors of the first forklift's
/// scenario, each forklift's driven path in its colour with its footprint every
/// `FLEET_FOOTPRINT_S`, and its start. Errors are handled as in [`render_svg`].
pub fn render_fleet_svg(fleet: &[(&str, &Scenario, &Trace)]) -> String {
    let Some(&(_, first, _)) = fleet.first() else {
        return String::from("<svg xmlns=\"http://www.w3.org/2000/svg\"/>\n");
    };
    let (mut lo, mut hi) = bounds(first, &Trace::new(1.0));
    for (_, sc, tr) in fleet {
        let (l, h) = bounds(sc, tr);
        lo = Point2::new(lo.x.min(l.x), lo.y.min(l.y));
        hi = Point2::new(hi.x.max(h.x), hi.y.max(h.y));
    }
    render_with((lo, hi), "sim::render_fleet_svg", |root, _| {
        draw_fleet(root, fleet, (lo, hi))
    })
}

/// A fleet's picture draws each footprint this often, s…
const FLEET_FOOTPRINT_S: f64 = 4.0;
/// … and a point of each driven path this often, s.
const FLEET_PATH_S: f64 = 0.5;

fn draw_fleet(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    fleet: &[(&str, &Scenario, &Trace)],
    (lo, hi): (Point2, Point2),
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let t_end = fleet
        .iter()
        .filter_map(|f| f.2.samples.last().map(|s| s.t_s))
        .fold(0.0, f64::max);
    let mut areas = None;
    let (mut chart, legend) = frame(
        root,
        &format!("{} forklifts sharing the map — {:.1} s", fleet.len(), t_end),
        &mut areas,
        (lo, hi),
    )?;
    draw_corridor(&mut chart, fleet[0].1)?;
    for (k, (_, sc, tr)) in fleet.iter().enumerate() {
        let c = fleet_colour(k);
        let mut next_t = 0.0;
        for s in &tr.samples {
            if s.t_s + 1e-9 >= next_t {
                let r = sc.robot.footprint(s.pose);
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        closed(&r),
                        c.mix(0.45).stroke_width(1),
                    )))
                    .map_err(e)?;
                next_t = s.t_s + FLEET_FOOTPRINT_S;
            }
        }
        // The driven path, a point every FLEET_PATH_S (long runs stay small files).
        let mut next_t = 0.0;
        let mut pts: Vec<(f64, f64)> = Vec::new();
        for s in &tr.samples {
            if s.t_s + 1e-9 >= next_t {
                pts.push((s.pose.x, s.pose.y));
                next_t = s.t_s + FLEET_PATH_S;
            }
        }
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(e)?;
        let s = sc.start;
        chart
            .draw_series(std::iter::once(Circle::new((s.x, s.y), 5, c.filled())))
            .map_err(e)?;
    }
    let font = TextStyle::from(("sans-serif", 13).into_font()).color(&BLACK);
    let mut x = (MARGIN_PX + Y_LABELS_PX) as i32;
    for (k, (name, _, _)) in fleet.iter().enumerate() {
        legend
            .draw(&PathElement::new(
                vec![(x, 17), (x + 22, 17)],
                fleet_colour(k).stroke_width(3),
            ))
            .map_err(e)?;
        legend.draw_text(name, &font, (x + 28, 10)).map_err(e)?;
        x += 36 + 8 * name.len() as i32;
    }
    legend
        .draw_text(
            &format!("footprint every {FLEET_FOOTPRINT_S} s; dot: start (parking place)"),
            &font,
            (x + 10, 10),
        )
        .map_err(e)?;
    Ok(())
}
