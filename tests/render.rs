//! The software renderer: coverage, shading, lines on and behind surfaces, camera directions,
//! framing, panels with titles, PNG output, degenerate scenes, and a picture of the bundled body.

mod common;

use std::time::Instant;

use common::{load, repo};
use darts::math::Vec3;
use darts::mesh::TriMesh;
use darts::render::{
    compose_panels, draw_text, render_panels, save_png, text_width, Framing, Projection, Scene,
    View,
};
use image::{Rgb, RgbImage};

const RED: [u8; 3] = [220, 40, 40];
const BLUE: [u8; 3] = [20, 40, 230];
const GREEN: [u8; 3] = [20, 200, 40];
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// An axis-aligned box centred at the origin with the given sizes, faces counter-clockwise outside.
fn cuboid(size: [f64; 3]) -> TriMesh {
    let positions = (0..8)
        .map(|i| {
            Vec3::new(
                size[0] * ((i & 1) as f64 - 0.5),
                size[1] * ((i >> 1 & 1) as f64 - 0.5),
                size[2] * ((i >> 2 & 1) as f64 - 0.5),
            )
        })
        .collect();
    let tris = [
        [0, 2, 1],
        [1, 2, 3], // -Z
        [4, 5, 6],
        [5, 7, 6], // +Z
        [0, 4, 2],
        [2, 4, 6], // -X
        [1, 3, 5],
        [3, 7, 5], // +X
        [0, 1, 4],
        [1, 5, 4], // -Y
        [2, 6, 3],
        [3, 6, 7], // +Y
    ];
    TriMesh::from_triangles(positions, &tris).unwrap()
}

fn px(img: &RgbImage, x: u32, y: u32) -> [u8; 3] {
    img.get_pixel(x, y).0
}

/// Pixels that are not the white background: (count, [xmin, xmax, ymin, ymax]).
fn coverage(img: &RgbImage) -> (usize, [u32; 4]) {
    let mut n = 0;
    let mut b = [u32::MAX, 0, u32::MAX, 0];
    for (x, y, p) in img.enumerate_pixels() {
        if *p != WHITE {
            n += 1;
            b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
        }
    }
    (n, b)
}

/// Reddish: red clearly above green and blue (a shaded red surface).
fn is_red(p: [u8; 3]) -> bool {
    p[0] > 60 && p[0] as i32 > 2 * p[1] as i32 && p[0] as i32 > 2 * p[2] as i32
}

fn is_blue(p: [u8; 3]) -> bool {
    p[2] > 150 && p[0] < 80 && p[1] < 80
}

#[test]
fn cube_front_view_covers_the_centre_and_leaves_the_corners() {
    let mut scene = Scene::new();
    scene.add_mesh(&cuboid([1.0; 3]), RED);
    let img = scene.render(&View::default());
    assert_eq!(img.dimensions(), (800, 800));
    // The unit square fills 800 px less a 40 px margin on each side: pixels 40..760.
    let centre = px(&img, 400, 400);
    assert!(is_red(centre), "centre {centre:?}");
    assert_ne!(centre, RED, "the front face is shaded, not flat");
    for (x, y) in [(0, 0), (799, 0), (0, 799), (799, 799), (20, 400), (400, 20)] {
        assert_eq!(*img.get_pixel(x, y), WHITE, "({x}, {y})");
    }
    let (_, b) = coverage(&img);
    for (got, want) in b.iter().zip([40, 759, 40, 759]) {
        assert!(got.abs_diff(want) <= 1, "coverage box {b:?}");
    }
}

#[test]
fn lines_show_on_the_surface_and_hide_behind_it() {
    let mut scene = Scene::new();
    scene.add_mesh(&cuboid([1.0; 3]), RED);
    // On the front face (z = 0.5) at y = +0.25, and on the back face at y = -0.25.
    let front = [Vec3::new(-0.5, 0.25, 0.5), Vec3::new(0.5, 0.25, 0.5)];
    let back = [Vec3::new(-0.5, -0.25, -0.5), Vec3::new(0.5, -0.25, -0.5)];
    scene.add_polyline(&front, false, BLUE, 3.0);
    scene.add_polyline(&back, false, BLUE, 3.0);
    let img = scene.render(&View::front());
    // y = +0.25 is 0.25 * 720 px above the centre: row 220; y = -0.25 is row 580.
    for x in [100, 400, 700] {
        assert!(
            is_blue(px(&img, x, 220)),
            "front line at x {x}: {:?}",
            px(&img, x, 220)
        );
        assert!(is_red(px(&img, x, 226)), "beside the line at x {x}");
        assert!(is_red(px(&img, x, 580)), "back line shows through at x {x}");
    }
    // From the back (yaw 180) the back line shows (screen right is -X, up still +Y) and the front one
    // does not.
    let img = scene.render(&View::back());
    for x in [100, 400, 700] {
        assert!(is_blue(px(&img, x, 580)), "back line at x {x}");
        assert!(is_red(px(&img, x, 220)), "front line hidden at x {x}");
    }
    // With an infinite bias lines draw on top of everything.
    scene.set_line_depth_bias_px(f64::INFINITY);
    let img = scene.render(&View::back());
    assert!(is_blue(px(&img, 400, 220)));
}

#[test]
fn camera_directions_are_as_documented() {
    // A wide, flat box: 4 along X, 1 along Y, 1 along Z, with markers at +X, +Y and +Z.
    let mut scene = Scene::new();
    scene.add_mesh(&cuboid([4.0, 1.0, 1.0]), RED);
    scene.add_points(&[Vec3::new(2.0, 0.0, 0.0)], BLUE, 9.0);
    scene.add_points(&[Vec3::new(0.0, 0.0, 0.5)], GREEN, 9.0);
    scene.add_points(&[Vec3::new(0.0, 0.5, 0.0)], [0, 0, 0], 9.0);
    let find = |img: &RgbImage, c: [u8; 3]| -> Vec<(u32, u32)> {
        img.enumerate_pixels()
            .filter(|(_, _, p)| p.0 == c)
            .map(|(x, y, _)| (x, y))
            .collect()
    };
    let mean = |v: &[(u32, u32)]| {
        assert!(!v.is_empty());
        let n = v.len() as f64;
        (
            v.iter().map(|p| p.0 as f64).sum::<f64>() / n,
            v.iter().map(|p| p.1 as f64).sum::<f64>() / n,
        )
    };

    // Front: wide and short, +X marker at the right edge, +Y marker at the top edge.
    let front = scene.render(&View::front());
    let (_, b) = coverage(&front);
    let (w, h) = (b[1] - b[0], b[3] - b[2]);
    assert!(w > 3 * h, "front coverage {w} x {h}");
    let (x, y) = mean(&find(&front, BLUE));
    assert!(
        (x - 760.0).abs() < 2.0 && (y - 400.0).abs() < 2.0,
        "+X at ({x}, {y})"
    );
    let (x, y) = mean(&find(&front, [0, 0, 0]));
    assert!(
        (x - 400.0).abs() < 2.0 && y < 400.0 - 80.0,
        "+Y at ({x}, {y})"
    );

    // Yaw 90: the camera is on +X, so the box is seen end on (1 x 1, a square filling the image),
    // +Z points left, and the +X marker is in front, at the centre.
    // (The +Z marker sits at x = 0, half hidden by the +X end from this side: draw markers on top.)
    let mut on_top = scene.clone();
    on_top.set_line_depth_bias_px(f64::INFINITY);
    let side = on_top.render(&View::side());
    let (_, b) = coverage(&side);
    let (w, h) = (b[1] - b[0], b[3] - b[2]);
    assert!(w.abs_diff(h) <= 2 && w > 700, "side coverage {w} x {h}");
    let (x, y) = mean(&find(&side, GREEN));
    assert!(
        (x - 40.0).abs() < 2.0 && (y - 400.0).abs() < 2.0,
        "+Z at ({x}, {y})"
    );
    let (x, y) = mean(&find(&side, BLUE));
    assert!(
        (x - 400.0).abs() < 2.0 && (y - 400.0).abs() < 2.0,
        "+X at ({x}, {y})"
    );
    // Yaw -90 mirrors it: +Z to the right, and the +X marker is behind the box.
    let other = on_top.render(&View::front().with_yaw(-90.0));
    let (x, _) = mean(&find(&other, GREEN));
    assert!((x - 760.0).abs() < 2.0, "+Z at x {x}");
    assert!(!find(&other, BLUE).is_empty());
    let other = scene.render(&View::front().with_yaw(-90.0));
    assert!(find(&other, BLUE).is_empty(), "+X marker hidden from -X");

    // Pitch 90 looks down: +Y marker in front at the centre, +Z toward the bottom.
    let top = scene.render(&View {
        pitch_degrees: 90.0,
        ..View::default()
    });
    let (x, y) = mean(&find(&top, [0, 0, 0]));
    assert!(
        (x - 400.0).abs() < 2.0 && (y - 400.0).abs() < 2.0,
        "+Y at ({x}, {y})"
    );
    let (_, y) = mean(&find(&top, GREEN));
    assert!(y > 440.0, "+Z at y {y}");

    // The projection agrees with the pictures.
    let p = Projection::fit(&View::side(), &[&scene]);
    let [x, y] = p.to_pixel(&Vec3::new(0.0, 0.0, 0.5));
    assert!(
        (x - 40.0).abs() < 1e-9 && (y - 400.0).abs() < 1e-9,
        "({x}, {y})"
    );
    assert!((p.pixels_per_unit() - 720.0).abs() < 1e-9);
}

#[test]
fn open_surfaces_are_two_sided() {
    // One triangle facing +Z, seen from the front and from the back.
    let tri = TriMesh::from_triangles(
        vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ],
        &[[0, 1, 2]],
    )
    .unwrap();
    let mut scene = Scene::new();
    scene.add_mesh(&tri, RED);
    let front = px(&scene.render(&View::front()), 400, 500);
    let back = px(&scene.render(&View::back()), 400, 500);
    assert!(is_red(front) && is_red(back), "{front:?} {back:?}");
    assert!(
        back[0] < front[0],
        "back faces are darker: {front:?} {back:?}"
    );
}

#[test]
fn vertex_colors_interpolate_and_are_checked() {
    let square = cuboid([1.0, 1.0, 1.0]);
    let mut colors = vec![[0, 0, 255]; 8];
    for (i, c) in colors.iter_mut().enumerate() {
        if i & 1 == 1 {
            *c = [255, 0, 0]; // +X corners red, -X corners blue
        }
    }
    let mut scene = Scene::new();
    scene.add_mesh_vertex_colors(&square, &colors).unwrap();
    let img = scene.render(&View::front());
    let left = px(&img, 60, 400);
    let right = px(&img, 740, 400);
    let mid = px(&img, 400, 400);
    assert!(left[2] > 4 * left[0].max(1), "left {left:?}");
    assert!(right[0] > 4 * right[2].max(1), "right {right:?}");
    assert!(
        mid[0].abs_diff(mid[2]) < 10 && mid[0] > 60,
        "middle {mid:?}"
    );
    let err = scene
        .add_mesh_vertex_colors(&square, &colors[..7])
        .unwrap_err();
    assert!(err.to_string().contains('7'), "{err}");
}

#[test]
fn degenerate_scenes_do_not_panic() {
    let view = View::default().with_size(64, 48);
    let empty = Scene::new().render(&view);
    assert_eq!(empty.dimensions(), (64, 48));
    assert!(empty.pixels().all(|p| *p == WHITE));

    // A single point: centred.
    let mut one = Scene::new();
    one.add_points(&[Vec3::new(3.0, -2.0, 7.0)], BLUE, 5.0);
    let img = one.render(&view);
    assert_eq!(px(&img, 32, 24), BLUE);
    assert_eq!(coverage(&img).1, [29, 34, 21, 26]);

    // A vertical line: fitted by its height only; a polyline of one point is a dot; NaN is skipped.
    let mut line = Scene::new();
    line.add_polyline(
        &[
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(f64::NAN, 0.0, 0.0),
        ],
        true,
        BLUE,
        f64::NAN,
    );
    line.add_polyline(&[Vec3::new(1.0, 0.5, 0.0)], false, GREEN, 3.0);
    let img = line.render(&view);
    let (_, b) = coverage(&img);
    assert!(b[0] >= 30 && b[1] <= 33 && b[2] <= 3 && b[3] >= 44, "{b:?}");

    // Zero size and silly margins.
    let tiny = View {
        width: 0,
        height: 0,
        margin: f64::NAN,
        yaw_degrees: f64::INFINITY,
        ..View::default()
    };
    assert_eq!(one.render(&tiny).dimensions(), (1, 1));
    assert_eq!(
        render_panels(&[], &view, 3, Framing::Shared).dimensions(),
        (64, 48)
    );
}

#[test]
fn panels_lay_out_titles_and_share_a_scale_on_request() {
    let mut small = Scene::new();
    small.add_mesh(&cuboid([1.0; 3]), RED);
    let mut big = Scene::new();
    big.add_mesh(&cuboid([2.0; 3]), RED);
    let view = View::default().with_size(200, 100);
    let panels = vec![("small".to_string(), small), ("big".to_string(), big)];

    let per = render_panels(&panels, &view, 2, Framing::PerPanel);
    // Two 200-px cells and a 2-px gap; a title strip of 7 * 2 + 2 * 6 = 26 px above 100 px.
    assert_eq!(per.dimensions(), (402, 126));
    let count = |img: &RgbImage, k: u32| {
        coverage(&image::imageops::crop_imm(img, k * 202, 26, 200, 100).to_image()).0
    };
    // Fitted to its own bounds, each cube fills 90 x 90 px.
    assert!(count(&per, 0).abs_diff(90 * 90) < 200, "{}", count(&per, 0));
    assert!(count(&per, 1).abs_diff(90 * 90) < 200, "{}", count(&per, 1));
    // Shared: the big cube fills 90 x 90 and the small one a quarter of that.
    let shared = render_panels(&panels, &view, 2, Framing::Shared);
    assert!(count(&shared, 1).abs_diff(90 * 90) < 200);
    assert!(
        count(&shared, 0).abs_diff(45 * 45) < 120,
        "{}",
        count(&shared, 0)
    );
    // Titles: dark pixels in the strip, centred over each cell.
    let strip = image::imageops::crop_imm(&per, 0, 0, 200, 26).to_image();
    let (n, b) = coverage(&strip);
    assert!(n > 50, "title pixels {n}");
    let tw = text_width("small", 2);
    // ('s' is inked in its first column, 'l' only in its middle three.)
    let start = (200 - tw) / 2;
    assert_eq!((b[0], b[1] + 1), (start, start + tw - 2));
    // The gap between cells is darker than the background.
    assert!(px(&per, 200, 60)[0] < 255);
    // One column stacks them.
    assert_eq!(
        render_panels(&panels, &view, 1, Framing::PerPanel).dimensions(),
        (200, 254)
    );
    // Without titles there is no strip; columns beyond the count are clamped.
    let untitled: Vec<_> = panels
        .iter()
        .map(|(_, s)| (String::new(), s.clone()))
        .collect();
    assert_eq!(
        render_panels(&untitled, &view, 9, Framing::PerPanel).dimensions(),
        (402, 100)
    );
}

#[test]
fn text_draws_and_clips() {
    let mut img = RgbImage::from_pixel(40, 10, WHITE);
    draw_text(&mut img, 1, 1, "HI", 1, [0, 0, 0]);
    // 'H': full columns 0 and 4, a bar on row 3.
    for row in 0..7 {
        assert_eq!(px(&img, 1, 1 + row), [0, 0, 0]);
        assert_eq!(px(&img, 5, 1 + row), [0, 0, 0]);
    }
    assert_eq!(px(&img, 3, 4), [0, 0, 0]);
    assert_eq!(px(&img, 3, 3), [255, 255, 255]);
    assert_eq!(text_width("HI", 1), 11);
    // Off the image in every direction: no panic.
    draw_text(&mut img, -100, -3, "clipped ~ text \u{e9}\n", 3, [0, 0, 0]);
    draw_text(&mut img, 39, 9, "x", 1, [0, 0, 0]);
}

#[test]
fn png_round_trips_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.png");
    let mut scene = Scene::new();
    scene.add_mesh(&cuboid([1.0; 3]), RED);
    let img = scene.render(&View::default().with_size(120, 90));
    save_png(&path, &img).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back.dimensions(), (120, 90));
    assert_eq!(back, img);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("cube.png")]);
    // A missing folder is created (every write's folder rule); a folder that is a file is an
    // error naming the file, and leaves nothing behind.
    save_png(&dir.path().join("new/folder/dir.png"), &img).unwrap();
    assert!(dir.path().join("new/folder/dir.png").is_file());
    std::fs::write(dir.path().join("file"), b"").unwrap();
    let err = save_png(&dir.path().join("file/dir.png"), &img).unwrap_err();
    assert!(
        err.to_string().contains("dir.png") && err.to_string().contains("is a file, not a folder"),
        "{err}"
    );
    let mut names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(names, ["cube.png", "file", "new"]);
}

#[test]
fn body_front_and_side() {
    let body = load("data/makehuman/body_tpose.obj");
    let mut scene = Scene::new();
    scene.add_mesh(&body, [205, 200, 195]);
    let t = Instant::now();
    let front = scene.render(&View::front());
    let elapsed = t.elapsed();
    let side = scene.render(&View::side());
    eprintln!(
        "body: {} vertices, front view 800x800 in {elapsed:?}",
        body.n_vertices()
    );
    assert!(elapsed.as_secs_f64() < 2.0, "{elapsed:?}");

    // T-pose from the front: about as wide as tall; the widest rows (the arms) in the upper part,
    // the head (narrow) at the top.
    let rows = |img: &RgbImage| -> Vec<u32> {
        (0..img.height())
            .map(|y| {
                (0..img.width())
                    .filter(|&x| *img.get_pixel(x, y) != WHITE)
                    .count() as u32
            })
            .collect()
    };
    let (_, b) = coverage(&front);
    let (w, h) = (b[1] - b[0], b[3] - b[2]);
    assert!(w > h * 8 / 10 && h > w * 8 / 10, "front {w} x {h}");
    let r = rows(&front);
    let widest = (0..r.len()).max_by_key(|&y| r[y]).unwrap() as u32;
    assert!(
        widest < b[2] + h / 3,
        "widest row {widest}, top {}, height {h}",
        b[2]
    );
    assert!(r[(b[2] + 5) as usize] < w / 10, "head at the top");
    // From the side it is tall and narrow.
    let (_, b) = coverage(&side);
    let (w, h) = (b[1] - b[0], b[3] - b[2]);
    assert!(h > 3 * w, "side {w} x {h}");

    let out = repo("target/render");
    std::fs::create_dir_all(&out).unwrap();
    let side = image::imageops::crop_imm(&side, 200, 0, 400, 800).to_image();
    let img = compose_panels(
        &[("front".into(), front), ("side (from +X)".into(), side)],
        2,
        [255; 3],
    );
    save_png(&out.join("body.png"), &img).unwrap();
}
