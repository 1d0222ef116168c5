//! Tests of the figures (each writes a real PNG or SVG from small synthetic inputs),
//! of marching squares and of text rendering without system fonts.

use super::*;
use gmm_core::{Gaussian, Mixture};
use gmr::Band;
use std::path::PathBuf;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// A directory for one test's figures, removed afterwards unless
/// `HILCPS_KEEP_TEST_FIGURES` is set (to look at them).
struct OutDir(PathBuf);

impl OutDir {
    fn new(test: &str) -> OutDir {
        let d = std::env::temp_dir().join(format!("hilcps-plot-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        OutDir(d)
    }
    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if std::env::var_os("HILCPS_KEEP_TEST_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Decodes a PNG into its size and RGB pixels.
fn png_pixels(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{} is not RGB", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Checks the PNG signature and returns the image size from the IHDR chunk.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 1000, "{} is only {} bytes", path.display(), bytes.len());
    assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |k: usize| u32::from_be_bytes(bytes[k..k + 4].try_into().unwrap());
    (be(16), be(20))
}

fn gaussian(mean: [f64; 2], sx: f64, sy: f64, rho: f64) -> Gaussian {
    Gaussian::new(mean.to_vec(), vec![sx * sx, rho * sx * sy, rho * sx * sy, sy * sy]).unwrap()
}

fn scene() -> SceneOverlay {
    SceneOverlay {
        lanes: vec![-5.0, 0.0, 5.0],
        obstacle: Some(Rect { x: [-1.0, 1.0], y: [3.0, 4.5] }),
        danger_zone: Some(Rect { x: [-1.5, 1.5], y: [2.5, 5.0] }),
        touch_pad: Some(Rect { x: [-1.0, 1.0], y: [-0.2, 0.0] }),
        start: Some([0.0, 10.0]),
        axis_names: ["px [m]".into(), "py [m]".into()],
    }
}

fn two_bumps() -> Mixture {
    Mixture::new(vec![0.6, 0.4], vec![gaussian([-2.0, 6.0], 1.0, 1.5, 0.3), gaussian([2.5, 5.0], 0.8, 1.0, -0.2)])
        .unwrap()
}

#[test]
fn gmr_bands_writes_a_png() {
    let out = OutDir::new("gmr_bands");
    let bands: Vec<Band> = (0..=112)
        .map(|k| {
            let t = k as f64 * 0.04;
            Band { at: vec![t], mean: vec![0.2 * (t * 1.5).sin(), 0.5 - 0.1 * t], sd: vec![0.05 + 0.02 * t, 0.2] }
        })
        .collect();
    let logs: Vec<InputLog> = (0..10)
        .map(|r| {
            let t: Vec<f64> = (0..=112).map(|k| k as f64 * 0.04).collect();
            let a = t.iter().map(|t| 0.2 * (t * 1.5).sin() + 0.01 * r as f64).collect();
            let b = t.iter().map(|t| 0.5 - 0.1 * t - 0.02 * r as f64).collect();
            InputLog { t, inputs: vec![a, b] }
        })
        .collect();
    let path = out.join("fig3.png");
    gmr_bands(&path, &bands, &logs, &["alpha [rad]".into(), "thrust T [N]".into()]).unwrap();
    let (w, h) = png_size(&path);
    assert_eq!((w, h), (1000, 40 + layout::KEY_HEIGHT + 2 * 330));
    // A label count that does not match the outputs is refused, and writes nothing.
    let bad = out.join("fig3-bad.png");
    assert!(gmr_bands(&bad, &bands, &logs, &["alpha".into()]).is_err());
    assert!(!bad.exists());
}

#[test]
fn input_logs_group_rows_by_trial() {
    let row = |trial, t, a| hilcps_dynamics::LogRow { trial, t, input: [a, -a], state: [0.0; 6] };
    let logs = InputLog::from_rows(&[row(3, 0.0, 1.0), row(3, 0.04, 2.0), row(5, 0.0, 3.0)]);
    assert_eq!(logs.len(), 2);
    assert_eq!(logs[0].t, vec![0.0, 0.04]);
    assert_eq!(logs[0].inputs, vec![vec![1.0, 2.0], vec![-1.0, -2.0]]);
    assert_eq!(logs[1].inputs[0], vec![3.0]);
}

#[test]
fn density_heatmaps_write_pngs_and_svg() {
    let out = OutDir::new("density_heatmaps");
    let s = scene();
    let e = Extent::around_scene(&s);
    let m = two_bumps();
    let g1 = position_density(&m, [0, 1], e, 120, 100).unwrap();
    // A start known exactly: a point mass, which has no density, is widened and marked.
    let pm = Mixture::single(Gaussian::point_mass(vec![0.0, 10.0]).unwrap());
    let g0 = position_density(&pm, [0, 1], e, 120, 100).unwrap();
    assert_eq!(g0.widened, vec![[0.0, 10.0]]);
    assert!(g0.max_density().is_finite() && g0.max_density() > 0.0);
    let traj: Vec<[f64; 2]> = (0..=40).map(|k| [0.05 * k as f64, 10.0 - 0.2 * k as f64]).collect();
    let panels = [
        DensityPanel { t: 0.0, grid: &g0, collision_probability: Some(0.0), position: Some([0.0, 10.0]) },
        DensityPanel { t: 1.5, grid: &g1, collision_probability: Some(1.2e-4), position: Some([1.0, 6.0]) },
    ];
    for (name, scale) in [("fig4-linear.png", ColourScale::Linear), ("fig4-log.png", ColourScale::Log { decades: 4.0 })]
    {
        let path = out.join(name);
        density_heatmaps(&path, &panels, &s, &traj, scale).unwrap();
        let (w, h) = png_size(&path);
        assert!(w > 2 * h / 2 && h > 300, "{w} x {h}");
    }
    let svg = out.join("fig4.svg");
    density_heatmaps(&svg, &panels[1..], &s, &[], ColourScale::Linear).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("P(collision)"), "{}", &text[..200.min(text.len())]);
    assert!(density_heatmaps(&svg, &[], &s, &[], ColourScale::Linear).is_err());
    assert!(density_heatmaps(&svg, &panels, &s, &[], ColourScale::Log { decades: 0.0 }).is_err());
}

#[test]
fn hdr_vs_hull_writes_a_png() {
    let out = OutDir::new("hdr_vs_hull");
    let s = scene();
    let m = two_bumps();
    let e = Extent::around_scene(&s);
    let g = position_density(&m, [0, 1], e, 150, 150).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
    let flat = m.sample_n(&mut rng, 500);
    let samples: Vec<[f64; 2]> = flat.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
    let hull = vec![[-5.0, 2.0], [5.0, 2.0], [5.0, 9.0], [-5.0, 9.0]];
    let peak = g.max_density();
    let levels = [
        HdrLevel { mass: 0.5, log_threshold: (0.5 * peak).ln() },
        HdrLevel { mass: 0.9, log_threshold: (0.1 * peak).ln() },
    ];
    let panels = [HdrPanel { t: 3.0, window: e, grid: Some(&g), levels: &levels, samples: &samples, hull: &hull }];
    let path = out.join("fig5.png");
    hdr_vs_hull(&path, &panels, &s).unwrap();
    // What a reader sees: both contour colours, the red hull and the grey samples.
    let (_, _, rgb) = png_pixels(&path);
    let count = |c: (u8, u8, u8)| rgb.chunks_exact(3).filter(|p| (p[0], p[1], p[2]) == c).count();
    assert!(count((8, 48, 107)) > 50, "the 50 % contour (dark blue) is missing");
    assert!(count((33, 113, 181)) > 50, "the 90 % contour (blue) is missing");
    assert!(count((255, 0, 0)) > 100, "the red hull is missing");
    assert!(count((120, 120, 120)) > 100, "the grey samples are missing");
    // Samples only (no grid, no levels): no contour colour at all.
    let only = [HdrPanel { t: 3.0, window: e, grid: None, levels: &[], samples: &samples, hull: &hull }];
    hdr_vs_hull(&path, &only, &s).unwrap();
    let (_, _, rgb) = png_pixels(&path);
    assert_eq!(rgb.chunks_exact(3).filter(|p| (p[0], p[1], p[2]) == (8, 48, 107)).count(), 0);
    let bad = [HdrPanel { t: 3.0, window: e, grid: None, levels: &levels, samples: &samples, hull: &hull }];
    assert!(hdr_vs_hull(&path, &bad, &s).is_err(), "levels without a grid");
}

#[test]
fn position_density_integrates_to_one_and_marginalises() {
    // A 3-D mixture whose position is coordinates 2 and 0.
    let g = Gaussian::new(vec![1.0, 50.0, -1.0], vec![1.0, 0.0, 0.3, 0.0, 4.0, 0.0, 0.3, 0.0, 0.5]).unwrap();
    let m = Mixture::single(g);
    let e = Extent::new([-6.0, 4.0], [-4.0, 6.0]);
    let grid = position_density(&m, [2, 0], e, 200, 200).unwrap();
    assert!((grid.mass() - 1.0).abs() < 1e-3, "mass {}", grid.mass());
    assert!(grid.widened.is_empty());
    // The peak is at (x2, x0) = (-1, 1).
    let k = grid.log_density.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
    let (i, j) = (k % grid.nx, k / grid.nx);
    assert!((grid.centre_x(i) + 1.0).abs() < 0.1 && (grid.centre_y(j) - 1.0).abs() < 0.1);
    // A point mass keeps its mass after widening.
    let pm = Mixture::single(Gaussian::point_mass(vec![0.0, 0.0]).unwrap());
    let grid = position_density(&pm, [0, 1], Extent::new([-1.0, 1.0], [-1.0, 1.0]), 100, 100).unwrap();
    assert!((grid.mass() - 1.0).abs() < 1e-6, "mass {}", grid.mass());
    assert!(position_density(&pm, [0, 1], e, 1, 10).is_err());
}

fn radial(n: usize, f: impl Fn(f64) -> f64) -> DensityGrid {
    DensityGrid::from_fn([-2.0, 2.0], [-2.0, 2.0], n, n, |x, y| f((x * x + y * y).sqrt())).unwrap()
}

#[test]
fn marching_squares_finds_a_circle() {
    // A Gaussian bump: {f >= exp(-r0^2 / 2)} is the disc of radius r0.
    let r0: f64 = 1.2;
    let g = radial(101, |r| (-0.5 * r * r).exp());
    let lines = contour_lines(&g, (-0.5 * r0 * r0).exp());
    assert_eq!(lines.len(), 1, "one closed curve");
    let l = &lines[0];
    assert_eq!(l.first(), l.last(), "closed");
    assert!(l.len() > 100, "{} points", l.len());
    for p in l {
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        assert!((r - r0).abs() < 2e-3, "point at radius {r}");
    }
    // The polygon's area is the disc's.
    let area: f64 = l.windows(2).map(|w| w[0][0] * w[1][1] - w[1][0] * w[0][1]).sum::<f64>().abs() / 2.0;
    let disc = std::f64::consts::PI * r0 * r0;
    assert!((area - disc).abs() / disc < 2e-3, "area {area} vs {disc}");
    // A cone has exactly linear edges: the crossings are exact up to the chord.
    let cone = radial(41, |r| 2.0 - r);
    for p in contour_segments(&cone, 1.0).iter().flatten() {
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        assert!((r - 1.0).abs() < 0.02, "cone point at radius {r}");
    }
}

#[test]
fn marching_squares_edge_cases() {
    let g = radial(51, |r| (-0.5 * r * r).exp());
    assert!(contour_lines(&g, 2.0).is_empty(), "above the maximum");
    assert!(contour_lines(&g, -1.0).is_empty(), "below the minimum");
    // Two separate bumps give two closed curves.
    let two = DensityGrid::from_fn([-4.0, 4.0], [-2.0, 2.0], 161, 81, |x, y| {
        (-0.5 * ((x - 2.0).powi(2) + y * y) / 0.25).exp() + (-0.5 * ((x + 2.0).powi(2) + y * y) / 0.25).exp()
    })
    .unwrap();
    let lines = contour_lines(&two, 0.5);
    assert_eq!(lines.len(), 2);
    assert!(lines.iter().all(|l| l.first() == l.last()));
    // A level set leaving the grid is an open polyline: the half-plane x >= 0.3.
    let ramp = DensityGrid::from_fn([-1.0, 1.0], [-1.0, 1.0], 20, 20, |x, _| x).unwrap();
    let lines = contour_lines(&ramp, 0.3);
    assert_eq!(lines.len(), 1);
    assert_ne!(lines[0].first(), lines[0].last());
    assert_eq!(lines[0].len(), 20);
    assert!(lines[0].iter().all(|p| (p[0] - 0.3).abs() < 1e-12));
    // A saddle: 2 x 2 grid with the diagonal corners high. The centre (mean 0.5) is
    // inside at level 0.4, so the high corners join and the two low ones are cut off;
    // at 0.6 the high corners are cut off. Either way two segments that do not cross.
    let saddle = DensityGrid {
        x: [0.0, 2.0],
        y: [0.0, 2.0],
        nx: 2,
        ny: 2,
        log_density: vec![1.0, 0.0, 0.0, 1.0],
        widened: Vec::new(),
    };
    for level in [0.4, 0.6] {
        let segs = contour_segments(&saddle, level);
        assert_eq!(segs.len(), 2, "level {level}");
        // Each segment cuts off one corner: its two points are on edges meeting there.
        for s in &segs {
            let d = ((s[0][0] - s[1][0]).powi(2) + (s[0][1] - s[1][1]).powi(2)).sqrt();
            assert!(d < 1.0, "segment {s:?} crosses the cell");
        }
        // Which corners are cut off depends on the level.
        let near =
            |c: [f64; 2]| segs.iter().any(|s| s.iter().all(|p| (p[0] - c[0]).abs() < 1.0 && (p[1] - c[1]).abs() < 1.0));
        if level < 0.5 {
            assert!(near([1.5, 0.5]) && near([0.5, 1.5]), "{segs:?}");
        } else {
            assert!(near([0.5, 0.5]) && near([1.5, 1.5]), "{segs:?}");
        }
    }
}

#[test]
fn text_renders_without_system_fonts() {
    // The embedded font is registered and rasterised by ab_glyph: no fontconfig or
    // system font directory is consulted (the `ttf` feature, which would, is off).
    register_fonts().unwrap();
    let (w, h) = (200u32, 60u32);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).unwrap();
        root.draw_text("Hilcps 1.5 s σ", &(FONT, 24).into_font().color(&BLACK), (5, 15)).unwrap();
        root.present().unwrap();
    }
    let dark = rgb.chunks_exact(3).filter(|p| p[0] < 100).count();
    assert!(dark > 200, "only {dark} dark pixels: text did not render");
    // The layout estimate comes from the font's metrics, not a fallback.
    let (tw, _) = (FONT, 24).into_font().box_size("Hilcps").unwrap();
    assert!((50..120).contains(&tw), "width {tw}");
}

#[test]
fn formatting_helpers() {
    assert_eq!(fmt_time(1.5), "1.5 s");
    assert_eq!(fmt_time(0.0), "0 s");
    assert_eq!(fmt_time(4.48), "4.48 s");
    assert_eq!(fmt_prob(0.0), "0");
    assert_eq!(fmt_prob(1.2e-4), "1.20e-4");
    assert_eq!(fmt_tick(0.25), "0.25");
    assert_eq!(fmt_tick(-5.0), "-5");
    assert_eq!(fmt_tick(-1.1e-16), "0");
    assert_eq!(layout::nice_ticks(0.0, 14.779, 5), vec![0.0, 2.5, 5.0, 7.5, 10.0, 12.5]);
    assert_eq!(layout::nice_ticks(-0.5, 0.5, 4), vec![-0.5, -0.25, 0.0, 0.25, 0.5]);
    assert_eq!(fmt_ticks(&[0.0, 0.00025, 0.0005, 0.00075, 0.001]), ["0", "2.5e-4", "5.0e-4", "7.5e-4", "1.0e-3"]);
    assert_eq!(fmt_ticks(&[0.0, 0.0025, 0.005, 0.0075, 0.01]), ["0", "0.0025", "0.0050", "0.0075", "0.0100"]);
    assert_eq!(fmt_ticks(&[0.0, 2.5, 5.0, 7.5, 10.0]), ["0", "2.5", "5.0", "7.5", "10.0"]);
    assert_eq!(grid_shape(4), (2, 2));
    assert_eq!(grid_shape(1), (1, 1));
    assert_eq!(grid_shape(3), (2, 2));
    let v = viridis(0.0);
    assert_eq!((v.0, v.1, v.2), (68, 1, 84));
}
