//! Tests of the render module: sizes, known pixels, and errors for bad input.

use tiny_skia::Pixmap;

use super::*;
use crona_sim::world::benchmark_world;

fn decode(png: &[u8]) -> Pixmap {
    Pixmap::decode_png(png).expect("the PNG decodes")
}

fn luma(pixmap: &Pixmap, x: u32, y: u32) -> f32 {
    let p = pixmap.pixel(x, y).expect("pixel inside the image");
    (0.2126 * p.red() as f32 + 0.7152 * p.green() as f32 + 0.0722 * p.blue() as f32) / 255.0
}

/// A map with nothing but the scene: no title, legend, scale bar or room names.
fn plain_style(px_per_m: f32) -> Style {
    Style {
        px_per_m: Some(px_per_m),
        text_scale: Some(1.0),
        show_title: false,
        show_legend: false,
        show_scale_bar: false,
        show_room_names: false,
        ..Style::default()
    }
}

/// Studio map at a fixed scale, without title or footer, so that pixel positions are known:
/// the map's top-left is scene (min_x − 0.3, max_y + 0.3) with min_x − 0.1 = wall outer face.
fn studio_plain(px_per_m: f32) -> Pixmap {
    let world = benchmark_world("studio").expect("studio loads");
    decode(&birds_eye(&world, &Overlay::default(), &plain_style(px_per_m)).expect("renders"))
}

#[test]
fn birds_eye_has_the_expected_size_and_decodes() {
    // Studio: rooms 5 × 6 m, walls 0.1 m thick → extent −0.1..5.1 × −0.1..6.1, plus 0.3 m pad.
    let pixmap = studio_plain(50.0);
    let margin = 22.0; // text_scale 1
    assert_eq!(pixmap.width(), (5.8f32 * 50.0 + 2.0 * margin).ceil() as u32);
    assert!(pixmap.height() as f32 >= 6.8 * 50.0);
}

#[test]
fn wall_pixels_are_dark_and_floor_pixels_light() {
    let s = 50.0;
    let pixmap = studio_plain(s);
    let x0 = ((pixmap.width() as f32 - 5.8 * s) / 2.0).round();
    let y0 = (22.0f32 * 0.8).round(); // header without a title
    let px = |x_m: f32, y_m: f32| ((x0 + (x_m + 0.4) * s) as u32, (y0 + (6.4 - y_m) * s) as u32);
    // The south wall runs along y = 0 from x = 0 to 5; the studio has no doors.
    let (wx, wy) = px(2.0, 0.0);
    assert!(luma(&pixmap, wx, wy) < 0.25, "wall at ({wx}, {wy})");
    let (wx, wy) = px(0.0, 2.2);
    assert!(luma(&pixmap, wx, wy) < 0.25, "west wall at ({wx}, {wy})");
    // Open floor between grid nodes, away from furniture: (3.0, 2.0) lies between nodes.
    let (fx, fy) = px(3.0, 2.0);
    assert!(luma(&pixmap, fx, fy) > 0.8, "floor at ({fx}, {fy})");
    // Outside the building (in the pad) is light too, but not the floor tint.
    let (ox, oy) = px(-0.25, 3.0);
    assert!(luma(&pixmap, ox, oy) > 0.8);
}

#[test]
fn bad_overlays_are_errors() {
    let world = benchmark_world("studio").expect("studio loads");
    let nodes = world.grid().len() as u32;
    let style = Style::default();
    let with = |overlay: Overlay| birds_eye(&world, &overlay, &style);
    assert!(matches!(
        with(Overlay {
            agent_starts: vec![(nodes, 0)],
            ..Overlay::default()
        }),
        Err(RenderError::NodeOutOfRange { node, .. }) if node == nodes
    ));
    assert!(matches!(
        with(Overlay {
            agent_starts: vec![(0, 4)],
            ..Overlay::default()
        }),
        Err(RenderError::HeadingOutOfRange { heading: 4, .. })
    ));
    assert!(matches!(
        with(Overlay {
            trajectories: vec![vec![(0, 0), (nodes + 7, 1)]],
            ..Overlay::default()
        }),
        Err(RenderError::NodeOutOfRange { .. })
    ));
    let objects = world.scene().file().objects.len();
    assert!(matches!(
        with(Overlay {
            targets: vec![objects],
            ..Overlay::default()
        }),
        Err(RenderError::ObjectOutOfRange { object, .. }) if object == objects
    ));
    let bad_style = Style {
        px_per_m: Some(f32::NAN),
        ..Style::default()
    };
    assert!(matches!(
        birds_eye(&world, &Overlay::default(), &bad_style),
        Err(RenderError::InvalidParameter {
            what: "px_per_m",
            ..
        })
    ));
    let huge = Style {
        px_per_m: Some(10_000.0),
        ..Style::default()
    };
    assert!(matches!(
        birds_eye(&world, &Overlay::default(), &huge),
        Err(RenderError::ImageSize { .. })
    ));
}

#[test]
fn overlay_renders_on_ranch() {
    let world = benchmark_world("ranch").expect("ranch loads");
    let grid = world.grid();
    let target = world.target_objects()[0].object;
    let mut path = vec![(0u32, 0u8)];
    for _ in 0..6 {
        let (node, heading) = path[path.len() - 1];
        match grid.neighbour(node, heading) {
            Some(next) => path.push((next, heading)),
            None => path.push((node, (heading + 1) % 4)),
        }
    }
    let overlay = Overlay {
        title: Some("Ranch episode".to_string()),
        subtitle: None,
        agent_starts: vec![(0, 0), (1, 1)],
        targets: vec![target],
        trajectories: vec![path],
    };
    let png = birds_eye(&world, &overlay, &Style::default()).expect("renders");
    let pixmap = decode(&png);
    assert!(pixmap.width() > 800 && pixmap.width() <= 2400);
}

#[test]
fn maze_stays_within_width() {
    let world = benchmark_world("maze").expect("maze loads");
    let png = birds_eye(&world, &Overlay::default(), &Style::default()).expect("renders");
    let pixmap = decode(&png);
    assert!(pixmap.width() <= 2400, "{} px", pixmap.width());
}

#[test]
fn depth_image_has_size_and_colours() {
    let resolution = 8;
    let depth: Vec<f32> = (0..64).map(|i| (i / 8) as f32 / 7.0).collect();
    let pixmap = decode(&depth_image(&depth, resolution, 4).expect("renders"));
    assert_eq!((pixmap.width(), pixmap.height()), (32, 32));
    // Row 0 (top) is near: bright; row 7 is far: dark.
    assert!(luma(&pixmap, 5, 1) > luma(&pixmap, 5, 30) + 0.4);

    let with_bar = decode(&depth_image_with_colour_bar(&depth, resolution, 16, 10.0).expect("bar"));
    assert!(with_bar.width() > 128 + 30 && with_bar.height() >= 128);
}

#[test]
fn bad_depth_is_an_error() {
    assert!(matches!(
        depth_image(&[0.5; 15], 4, 1),
        Err(RenderError::BufferLength {
            expected: 16,
            actual: 15,
            ..
        })
    ));
    let mut depth = vec![0.5; 16];
    depth[3] = f32::NAN;
    assert!(matches!(
        depth_image(&depth, 4, 1),
        Err(RenderError::NonFinite { index: 3, .. })
    ));
    depth[3] = 1.5;
    assert!(matches!(
        depth_image(&depth, 4, 1),
        Err(RenderError::OutOfRange { index: 3, .. })
    ));
    assert!(matches!(
        depth_image(&[0.5; 16], 4, 0),
        Err(RenderError::InvalidParameter {
            what: "scale_px",
            ..
        })
    ));
    assert!(matches!(
        depth_image_with_colour_bar(&[0.5; 16], 4, 1, f32::INFINITY),
        Err(RenderError::InvalidParameter {
            what: "max_depth_m",
            ..
        })
    ));
    assert!(matches!(
        depth_image(&[], 0, 1),
        Err(RenderError::InvalidParameter { what: "shape", .. })
    ));
}

#[test]
fn spectrogram_puts_channels_side_by_side_low_frequencies_down() {
    let (channels, rows, cols) = (2, 65, 26);
    let mut values = vec![0.0f32; channels * rows * cols];
    // Loud lowest bin in the left channel only.
    values[..cols].fill(10.0);
    let scale = 3;
    let pixmap = decode(&spectrogram_image(&values, channels, rows, cols, scale).expect("renders"));
    let gap = 6;
    assert_eq!(pixmap.width(), (2 * cols * 3 + gap) as u32);
    assert_eq!(pixmap.height(), (rows * 3) as u32);
    let bottom = pixmap.height() - 1;
    assert!(
        luma(&pixmap, 4, bottom) > 0.8,
        "loud low bin is bright at the bottom"
    );
    assert!(
        luma(&pixmap, 4, 0) < 0.1,
        "quiet high bin is dark at the top"
    );
    let right = (cols * 3 + gap + 4) as u32;
    assert!(
        luma(&pixmap, right, bottom) < 0.1,
        "the right channel is quiet"
    );
    assert!(matches!(
        spectrogram_image(&values[1..], channels, rows, cols, scale),
        Err(RenderError::BufferLength { .. })
    ));
}

#[test]
fn gray_and_heatmap_check_their_input() {
    let png = gray_image(&[0.0, 1.0, 0.5, 0.25], 2, 2, 2).expect("renders");
    let pixmap = decode(&png);
    assert_eq!((pixmap.width(), pixmap.height()), (4, 4));
    assert!(luma(&pixmap, 3, 0) > 0.99 && luma(&pixmap, 0, 0) < 0.01);
    assert!(matches!(
        gray_image(&[2.0], 1, 1, 1),
        Err(RenderError::OutOfRange { .. })
    ));
    assert!(heatmap(&[-3.0, 7.0], 1, 2, 1, ColourMap::Turbo, None).is_ok());
    assert!(matches!(
        heatmap(&[1.0, 2.0], 1, 2, 1, ColourMap::Viridis, Some((1.0, 1.0))),
        Err(RenderError::InvalidParameter { what: "range", .. })
    ));
    assert!(matches!(
        heatmap(&[f32::NEG_INFINITY, 2.0], 1, 2, 1, ColourMap::Viridis, None),
        Err(RenderError::NonFinite { index: 0, .. })
    ));
}

#[test]
fn rgb_image_checks_its_length() {
    let pixmap = decode(&rgb_image(&[255, 0, 0, 0, 0, 255], 1, 2, 3).expect("renders"));
    assert_eq!((pixmap.width(), pixmap.height()), (6, 3));
    let p = pixmap.pixel(4, 1).expect("inside");
    assert_eq!((p.red(), p.blue()), (0, 255));
    assert!(matches!(
        rgb_image(&[0; 5], 1, 2, 1),
        Err(RenderError::BufferLength {
            expected: 6,
            actual: 5,
            ..
        })
    ));
}

#[test]
fn the_legend_names_the_trajectory_and_its_end() {
    let world = benchmark_world("studio").expect("studio loads");
    let overlay = Overlay {
        agent_starts: vec![(0, 0)],
        trajectories: vec![vec![(0, 0), (1, 0)]],
        ..Overlay::default()
    };
    let labels: Vec<String> = birds_eye::legend_entries(&world, &overlay, &Style::default())
        .into_iter()
        .map(|(_, l)| l)
        .collect();
    assert!(
        labels.iter().any(|l| l.starts_with("trajectory (")),
        "{labels:?}"
    );
    assert!(
        labels.iter().any(|l| l.starts_with("trajectory end")),
        "{labels:?}"
    );
    assert!(labels.contains(&"agent 0 start".to_string()), "{labels:?}");
    let without: Vec<String> =
        birds_eye::legend_entries(&world, &Overlay::default(), &Style::default())
            .into_iter()
            .map(|(_, l)| l)
            .collect();
    assert!(
        !without.iter().any(|l| l.starts_with("trajectory")),
        "{without:?}"
    );
}

#[test]
fn node_labels_write_the_indices() {
    let world = benchmark_world("studio").expect("studio loads");
    let plain = plain_style(60.0);
    let labelled = Style {
        show_node_labels: true,
        ..plain.clone()
    };
    let a = decode(&birds_eye(&world, &Overlay::default(), &plain).expect("renders"));
    let b = decode(&birds_eye(&world, &Overlay::default(), &labelled).expect("renders"));
    assert_eq!((a.width(), a.height()), (b.width(), b.height()));
    let changed = a
        .pixels()
        .iter()
        .zip(b.pixels())
        .filter(|(p, q)| p != q)
        .count();
    // Every node gets a few digits' worth of ink.
    assert!(
        changed > world.grid().len() * 10,
        "{changed} pixels changed"
    );
}

#[test]
fn a_titled_depth_image_has_a_title_band() {
    let resolution = 8;
    let depth: Vec<f32> = (0..64).map(|i| (i / 8) as f32 / 7.0).collect();
    let plain = decode(&depth_image_with_colour_bar(&depth, resolution, 16, 5.0).expect("bar"));
    let title = [
        "studio, node 3 at (1.5, 2.5) m",
        "heading 90°, 90° field of view",
    ];
    let titled = decode(&depth_image_titled(&depth, resolution, 16, 5.0, &title).expect("titled"));
    assert!(titled.height() > plain.height());
    assert!(titled.width() >= plain.width());
    let band = titled.height() - plain.height();
    let ink = (0..band)
        .flat_map(|y| (0..titled.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| luma(&titled, x, y) < 0.5)
        .count();
    assert!(ink > 50, "the title band holds text ({ink} dark pixels)");
}
