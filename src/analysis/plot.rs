//! PNG plots of `dembreak analyze` (plotters, bitmap backend). Text is drawn with DejaVu Sans,
//! compiled into the binary (`data/fonts/DejaVuSans.ttf`, free licence beside it) and
//! registered once, so no system font is needed.
//!
//! * `topsize.png` (and `topsize-MODE.png` per breakage mode when a call holds several):
//!   ln(m₁/m₁(0)) against grinding time per ensemble, the seeds' range as a
//!   band, the first-order line and the Bilgili–Scarlett curve;
//! * `lambda_energy.png`: λ against the strike energy ½V² with 95 % intervals and the
//!   exponential fit;
//! * `energy_pdf-NAME.png`: collision-energy densities at the first, middle and last strike;
//! * `psd-NAME.png`: cumulative passing against size, one curve per strike;
//! * `pbm-NAME.png`: class masses, DEM (points) against the PBM (lines).

use super::data::{energy_pdf, psd, Ensemble, LambdaFit, PbmCheck, Report};
use anyhow::{anyhow, Context};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");

/// Register the bundled font as "sans-serif" (idempotent). Benches call it too: enabling
/// plotters' ab_glyph text also routes criterion's own plots through it.
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

const SIZE: (u32, u32) = (1000, 650);

/// Draw a chart's legend (series labels) on a translucent white box at `pos`.
macro_rules! legend {
    ($chart:expr, $pos:expr, $size:expr) => {
        $chart
            .configure_series_labels()
            .position($pos)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", $size))
            .draw()
            .map_err(err)?
    };
}

/// A line through `pts` with a dot at each point, labelled in the legend when `label` is given.
fn line_with_points<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    pts: &[(f64, f64)],
    c: RGBColor,
    label: Option<String>,
) -> anyhow::Result<()>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let series = chart.draw_series(LineSeries::new(pts.to_vec(), c.stroke_width(2))).map_err(err)?;
    if let Some(label) = label {
        series.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(err)?;
    Ok(())
}

fn colour(k: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[k % C.len()]
}

/// A file-safe form of a name.
fn slug(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

/// Range with a margin; a degenerate range is widened.
fn span(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(1.0) {
        return (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0));
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// Every plot.
pub fn all(
    ens: &[Ensemble],
    pbm: &[PbmCheck],
    lambda: &[LambdaFit],
    out: &Path,
    report: &mut Report,
) -> anyhow::Result<()> {
    register_fonts();
    let mut put = |name: String, f: &dyn Fn(&Path) -> anyhow::Result<()>| -> anyhow::Result<()> {
        let path = out.join(name);
        f(&path).with_context(|| format!("cannot draw {}", path.display()))?;
        report.files.push(path);
        Ok(())
    };
    put("topsize.png".into(), &|p| topsize(&all_refs(ens), "", p))?;
    // One plot per breakage mode, when a call holds several (peak, peak without crushing,
    // opening): the curves of one mode side by side.
    let mut modes: Vec<(String, Vec<&Ensemble>)> = Vec::new();
    for e in ens {
        let m = mode_of(e);
        match modes.iter_mut().find(|(k, _)| *k == m) {
            Some((_, v)) => v.push(e),
            None => modes.push((m, vec![e])),
        }
    }
    if modes.len() > 1 {
        for (m, group) in &modes {
            put(format!("topsize-{m}.png"), &|p| topsize(group, &format!(" ({m})"), p))?;
        }
    }
    put("lambda_energy.png".into(), &|p| lambda_energy(lambda, p))?;
    for e in ens {
        if energy_pdf(e).is_some() {
            put(format!("energy_pdf-{}.png", slug(&e.name)), &|p| energy_plot(e, p))?;
        }
        put(format!("psd-{}.png", slug(&e.name)), &|p| psd_plot(e, p))?;
    }
    for c in pbm {
        put(format!("pbm-{}.png", slug(&c.name)), &|p| pbm_plot(c, p))?;
    }
    Ok(())
}

fn all_refs<'a, 'b>(ens: &'a [Ensemble<'b>]) -> Vec<&'a Ensemble<'b>> {
    ens.iter().collect()
}

/// The breakage mode of an ensemble: `peak`, `opening`, with `-nocrush` when crushing is off.
fn mode_of(e: &Ensemble) -> String {
    match &e.runs[0].scene.breakage {
        Some(b) => {
            let at = if b.replace_at == crate::scene::ReplaceAt::Peak { "peak" } else { "opening" };
            format!("{at}{}", if b.crush { "" } else { "-nocrush" })
        }
        None => "no-breakage".into(),
    }
}

/// The last strike a run recorded.
fn last_strike(e: &Ensemble) -> u64 {
    e.runs.iter().flat_map(|r| r.strikes.last().map(|x| x.impact)).max().unwrap_or(0)
}

/// The top size's share of the feed pooled over the seeds after strike `s`: a member that
/// stopped because its top size was gone counts 0; `None` when a member stopped otherwise.
fn pooled_top(e: &Ensemble, s: u64) -> Option<f64> {
    let mut sum = 0.0;
    for r in &e.runs {
        match r.row(s) {
            Some(x) => sum += x.top_mass / r.feed_mass(),
            None if r.strikes.last().is_some_and(|x| x.top_mass == 0.0) => {}
            None => return None,
        }
    }
    Some(sum / e.runs.len() as f64)
}

fn topsize(ens: &[&Ensemble], title: &str, path: &Path) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_max = ens.iter().map(|e| last_strike(e) as f64 * e.period()).fold(0.0, f64::max).max(1e-3);
    let pooled_min =
        ens.iter().flat_map(|e| (1..=last_strike(e)).filter_map(|s| pooled_top(e, s))).filter(|&m| m > 0.0);
    let y_min = ens
        .iter()
        .flat_map(|e| e.runs.iter().flat_map(|r| r.top_points().0.into_iter().map(|p| p.1)))
        .chain(pooled_min.map(f64::ln))
        .fold(0.0, f64::min);
    let (y0, _) = span(y_min, 0.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Top-size decay{title}: ln(m₁/m₁(0)), likelihood and least-squares fits"), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max * 1.02, y0..0.05)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("grinding time t = strikes × period (s)")
        .y_desc("ln(m₁ / m₁(0))")
        .draw()
        .map_err(err)?;
    for (k, e) in ens.iter().enumerate() {
        let c = colour(k);
        let n = last_strike(e);
        // Band: the seeds' range per strike (points with m₁ > 0).
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        let mut pooled = Vec::new();
        for s in 1..=n {
            let t = s as f64 * e.period();
            if let Some(m) = pooled_top(e, s).filter(|&m| m > 0.0) {
                pooled.push((t, m.ln()));
            }
            let ys: Vec<f64> = e
                .runs
                .iter()
                .filter_map(|r| r.row(s).filter(|x| x.top_mass > 0.0).map(|x| (x.top_mass / r.feed_mass()).ln()))
                .collect();
            if !ys.is_empty() {
                lo.push((t, ys.iter().copied().fold(f64::INFINITY, f64::min)));
                hi.push((t, ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)));
            }
        }
        if e.runs.len() > 1 && !lo.is_empty() {
            let mut poly = hi.clone();
            poly.extend(lo.iter().rev());
            chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.15)))).map_err(err)?;
        }
        chart
            .draw_series(pooled.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(err)?
            .label(format!("{} ({} seeds)", e.name, e.runs.len()))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        // Both fits have the form ln m₁ = −S₁init (t + λt²/2); drawn over the data's range.
        let t_end = n as f64 * e.period();
        let curve = |s_init: f64, lambda: f64| {
            (0..=100)
                .map(move |i| t_end * f64::from(i) / 100.0)
                .map(move |t| (t, -s_init * t * (1.0 + 0.5 * lambda * t)))
                .filter(move |p| p.1 >= y0)
        };
        if let Some(f) = e.kinetics.mle {
            chart.draw_series(LineSeries::new(curve(f.s_init, f.lambda), c.stroke_width(2))).map_err(err)?;
        }
        if let Some(b) = e.kinetics.bilgili {
            chart
                .draw_series(DashedLineSeries::new(curve(b.s_init, b.lambda), 6, 4, c.stroke_width(1)))
                .map_err(err)?;
        }
    }
    legend!(chart, SeriesLabelPosition::LowerLeft, 15);
    root.draw(&Text::new(
        "points: top-size share pooled over seeds; band: seeds' range; solid: likelihood S₁init(1 + λt); dashed: the study's least squares",
        (90, 42),
        ("sans-serif", 14),
    ))
    .map_err(err)?;
    root.present().map_err(err)
}

fn lambda_energy(fits: &[LambdaFit], path: &Path) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let pts: Vec<&(f64, f64, Option<super::fit::Interval>, String)> =
        fits.iter().flat_map(|f| f.points.iter()).collect();
    let mle: Vec<&(f64, f64, (f64, f64))> = fits.iter().flat_map(|f| f.likelihood.iter()).collect();
    // Room on the right for the points' labels.
    let (x0, x1) = span(0.0, 1.3 * pts.iter().map(|p| p.0).fold(1.0, f64::max));
    let lo = pts.iter().map(|p| p.2.map_or(p.1, |c| c.lo)).chain(mle.iter().map(|p| p.2 .0)).fold(0.0, f64::min);
    let hi = pts.iter().map(|p| p.2.map_or(p.1, |c| c.hi)).chain(mle.iter().map(|p| p.2 .1)).fold(0.0, f64::max);
    let (y0, y1) = span(lo, hi);
    let mut chart = ChartBuilder::on(&root)
        .caption("λ against strike energy E = ½V² (95 % intervals)", ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0.max(0.0)..x1, y0..y1)
        .map_err(err)?;
    chart.configure_mesh().x_desc("strike energy E (J/kg)").y_desc("λ (1/s)").draw().map_err(err)?;
    chart.draw_series(LineSeries::new([(x0.max(0.0), 0.0), (x1, 0.0)], BLACK.mix(0.4))).map_err(err)?;
    // The study's least-squares points sit a little to the right of the likelihood's.
    let shift = 0.012 * (x1 - x0);
    for (k, f) in fits.iter().enumerate() {
        let c = colour(k);
        chart
            .draw_series(f.likelihood.iter().map(|p| Circle::new((p.0, p.1), 5, c.filled())))
            .map_err(err)?
            .label(format!("{}: likelihood (profile intervals)", f.label))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
        chart
            .draw_series(
                f.likelihood.iter().map(|p| ErrorBar::new_vertical(p.0, p.2 .0, p.1, p.2 .1, c.stroke_width(2), 10)),
            )
            .map_err(err)?;
        chart
            .draw_series(f.points.iter().map(|p| Circle::new((p.0 + shift, p.1), 5, c.stroke_width(2))))
            .map_err(err)?
            .label("the study's least squares (bootstrap intervals)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.stroke_width(2)));
        chart
            .draw_series(f.points.iter().filter_map(|p| {
                p.2.map(|ci| ErrorBar::new_vertical(p.0 + shift, ci.lo, p.1, ci.hi, c.mix(0.5).stroke_width(1), 8))
            }))
            .map_err(err)?;
        chart
            .draw_series(f.points.iter().map(|p| {
                Text::new(format!("   {}", p.3), (p.0 + shift, p.1), ("sans-serif", 13).into_font().color(&c))
            }))
            .map_err(err)?;
        if let Some((a, b, _)) = f.fit {
            let e_max = f.points.iter().map(|p| p.0).fold(0.0, f64::max);
            let curve = (0..=100)
                .map(|i| e_max * f64::from(i) / 100.0)
                .map(|e| (e, a * (b * e).exp()))
                .filter(|p| p.1 >= y0 && p.1 <= y1);
            chart.draw_series(LineSeries::new(curve, c.stroke_width(2))).map_err(err)?;
            root.draw(&Text::new(
                format!("least-squares λ fitted by λ = {a:.3e} · exp({b:.4} E)"),
                (90, 60 + 20 * k as i32),
                ("sans-serif", 15).into_font().color(&c),
            ))
            .map_err(err)?;
        }
    }
    legend!(chart, SeriesLabelPosition::LowerRight, 13);
    root.present().map_err(err)
}

fn energy_plot(e: &Ensemble, path: &Path) -> anyhow::Result<()> {
    let pdf = energy_pdf(e).expect("checked by the caller");
    let n = pdf.strikes.len();
    let mut picks = vec![1, n.div_ceil(2), n];
    picks.dedup();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let d_max = pdf.strikes.iter().flat_map(|s| s.1.iter()).copied().fold(0.0, f64::max);
    let d_min = pdf.strikes.iter().flat_map(|s| s.1.iter()).copied().filter(|&d| d > 0.0).fold(f64::INFINITY, f64::min);
    let (x0, x1) = (pdf.edges[0], pdf.edges[pdf.edges.len() - 1]);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}: collision-energy density per strike (log bins)", e.name), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((x0..x1).log_scale(), ((0.5 * d_min).min(d_max * 1e-6)..2.0 * d_max).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("collision energy E_c (J)")
        .y_desc("probability density (1/J)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(err)?;
    for (k, &s) in picks.iter().enumerate() {
        let (counts, dens) = &pdf.strikes[s - 1];
        let c = colour(k);
        let total: usize = counts.iter().sum();
        let pts: Vec<(f64, f64)> = (0..dens.len())
            .filter(|&b| dens[b] > 0.0)
            .map(|b| ((pdf.edges[b] * pdf.edges[b + 1]).sqrt(), dens[b]))
            .collect();
        line_with_points(&mut chart, &pts, c, Some(format!("strike {s} ({total} collisions)")))?;
    }
    legend!(chart, SeriesLabelPosition::UpperRight, 15);
    root.present().map_err(err)
}

fn psd_plot(e: &Ensemble, path: &Path) -> anyhow::Result<()> {
    let curves = psd(e);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let sizes: Vec<f64> = curves[0].1.iter().map(|p| p.0).collect();
    let (x0, x1) = (0.8 * sizes[0], 1.25 * sizes[sizes.len() - 1]);
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}: cumulative size distribution per strike (mean over seeds)", e.name), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), 0.0..1.02)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("size x (mm, log scale; points at the sieve sizes and the feed size)")
        .y_desc("mass fraction finer than x")
        .x_label_formatter(&|v| format!("{:.1} mm", v * 1e3))
        .draw()
        .map_err(err)?;
    let n = curves.len().max(2) - 1;
    for (k, (s, pts)) in curves.iter().enumerate() {
        let shade = (k as f64 / n as f64).clamp(0.0, 1.0);
        let c = RGBColor(
            (30.0 + 200.0 * shade) as u8,
            (60.0 + 60.0 * (1.0 - shade)) as u8,
            (200.0 * (1.0 - shade) + 30.0) as u8,
        );
        let labelled = k == 0 || k == curves.len() - 1 || k == curves.len() / 2;
        line_with_points(&mut chart, pts, c, labelled.then(|| format!("after strike {s}")))?;
    }
    legend!(chart, SeriesLabelPosition::UpperLeft, 15);
    root.present().map_err(err)
}

fn pbm_plot(c: &PbmCheck, path: &Path) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_max = c.times.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: class masses, DEM (points) vs first-order PBM (lines; rates from strikes 1–{})",
                c.name, c.window
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max * 1.02, 0.0..1.02)
        .map_err(err)?;
    chart.configure_mesh().x_desc("grinding time t (s)").y_desc("mass fraction of the feed").draw().map_err(err)?;
    for i in 0..c.class_names.len() {
        let col = colour(i);
        let dem: Vec<(f64, f64)> = c.times.iter().zip(&c.dem).map(|(&t, m)| (t, m[i])).collect();
        let model: Vec<(f64, f64)> = c.fine_times.iter().zip(&c.fine).map(|(&t, m)| (t, m[i])).collect();
        chart
            .draw_series(dem.iter().map(|&p| Circle::new(p, 4, col.filled())))
            .map_err(err)?
            .label(format!("{} (S = {:.3} 1/s)", c.class_names[i], c.model.s[i]))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        chart.draw_series(LineSeries::new(model, col.stroke_width(2))).map_err(err)?;
    }
    legend!(chart, SeriesLabelPosition::UpperRight, 15);
    root.present().map_err(err)
}
