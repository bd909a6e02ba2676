//! The half-edge mesh: connectivity invariants, topology queries, triangulation, sub-meshes,
//! subdivision and file round trips.

mod common;

use common::{load, repo};
use darts::io::{self, obj, ply};
use darts::math::Vec3;
use darts::mesh::geometry::{bounding_box, edge_lengths, face_areas, face_normals};
use darts::mesh::subdivide::upsample;
use darts::mesh::submesh::extract_faces;
use darts::mesh::topology::{boundary_loops, connected_components, euler_characteristic, genus};
use darts::mesh::{build, BuildOptions, FaceId, HalfedgeMesh, Polygons, TriMesh, VertexId};

const MESHES: [&str; 6] = [
    "data/makehuman/body_tpose.obj",
    "data/makehuman/body_apose.obj",
    "data/makehuman/helper_tights_apose.obj",
    "data/makehuman/helper_skirt_apose.obj",
    "data/cgal_arap/cactus.off",
    "data/anny_lowpoly/notoes_collapse5pc.obj",
];

fn check_invariants(c: &HalfedgeMesh) {
    for h in c.halfedges() {
        assert_eq!(h.twin().twin(), h);
        assert_eq!(c.tail(h.twin()), c.head(h));
        assert_eq!(
            c.tail(c.next(h)),
            c.head(h),
            "{h}: next does not continue at the head"
        );
        if let Some(f) = c.face(h) {
            assert_eq!(c.next(c.next(c.next(h))), h, "{h}: face is not a triangle");
            assert_eq!(c.face(c.next(h)), Some(f));
        }
        assert!(
            c.face(h).is_some() || c.face(h.twin()).is_some(),
            "{h}: edge without faces"
        );
    }
    for v in c.vertices() {
        let ring: Vec<VertexId> = c.one_ring(v).collect();
        assert_eq!(ring.len(), c.degree(v));
        let mut sorted = ring.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), ring.len(), "{v}: repeated neighbour");
        // Consecutive neighbours share a face with v (the ring is ordered).
        let closed = !c.is_boundary_vertex(v);
        let pairs = if closed { ring.len() } else { ring.len() - 1 };
        for i in 0..pairs {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            assert!(
                c.vertex_faces(v).any(|f| {
                    let t = c.face_vertices(f);
                    t.contains(&a) && t.contains(&b)
                }),
                "{v}: neighbours {a} and {b} are not consecutive"
            );
        }
        assert_eq!(c.tail(c.vertex_halfedge(v)), v);
    }
    for f in c.faces() {
        let [h0, h1, h2] = c.face_halfedges(f);
        assert_eq!(c.face(h0), Some(f));
        assert_eq!(c.next(h0), h1);
        assert_eq!(c.next(h1), h2);
    }
}

#[test]
fn connectivity_invariants_hold_on_every_bundled_mesh() {
    for rel in MESHES {
        check_invariants(&load(rel).connectivity);
    }
}

#[test]
fn body_is_one_closed_genus_zero_component() {
    for rel in [
        "data/makehuman/body_tpose.obj",
        "data/makehuman/body_apose.obj",
    ] {
        let m = load(rel);
        assert_eq!(m.n_vertices(), 13_380);
        assert_eq!(m.n_faces(), 2 * 13_378);
        assert_eq!(connected_components(&m.connectivity).count, 1);
        assert_eq!(genus(&m.connectivity), 0);
        assert_eq!(euler_characteristic(&m.connectivity), 2);
        assert!(boundary_loops(&m.connectivity).is_empty());
    }
}

#[test]
fn garment_proxies_report_their_boundary_loops() {
    let tights = load("data/makehuman/helper_tights_apose.obj");
    let mut sizes: Vec<usize> = boundary_loops(&tights.connectivity)
        .iter()
        .map(Vec::len)
        .collect();
    sizes.sort();
    assert_eq!(sizes, vec![12, 12, 26]);
    assert_eq!(genus(&tights.connectivity), 0);
    let skirt = load("data/makehuman/helper_skirt_apose.obj");
    let sizes: Vec<usize> = boundary_loops(&skirt.connectivity)
        .iter()
        .map(Vec::len)
        .collect();
    assert_eq!(sizes, vec![36, 36]);
}

#[test]
fn boundary_loops_follow_the_faces_and_start_at_their_smallest_vertex() {
    let m = load("data/makehuman/helper_tights_apose.obj");
    let c = &m.connectivity;
    for l in boundary_loops(c) {
        assert_eq!(l[0], *l.iter().min().unwrap());
        for i in 0..l.len() {
            let (a, b) = (l[i], l[(i + 1) % l.len()]);
            let h = c
                .outgoing(a)
                .find(|&h| c.head(h) == b)
                .expect("loop edge exists");
            assert!(c.face(h).is_some() && c.is_boundary_halfedge(h.twin()));
        }
    }
}

fn torus(n: u32, m: u32) -> TriMesh {
    let mut p = Vec::new();
    for i in 0..n {
        for j in 0..m {
            let (u, v) = (
                i as f64 / n as f64 * std::f64::consts::TAU,
                j as f64 / m as f64 * std::f64::consts::TAU,
            );
            p.push(Vec3::new(
                (2.0 + v.cos()) * u.cos(),
                (2.0 + v.cos()) * u.sin(),
                v.sin(),
            ));
        }
    }
    let id = |i: u32, j: u32| (i % n) * m + (j % m);
    let mut f = Vec::new();
    for i in 0..n {
        for j in 0..m {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh::from_triangles(p, &f).unwrap()
}

#[test]
fn torus_has_genus_one_and_two_tori_two_components() {
    let t = torus(12, 8);
    check_invariants(&t.connectivity);
    assert_eq!(euler_characteristic(&t.connectivity), 0);
    assert_eq!(genus(&t.connectivity), 1);
    // Two copies side by side.
    let mut p: Vec<Vec3> = t.positions.as_slice().to_vec();
    p.extend(
        t.positions
            .as_slice()
            .iter()
            .map(|x| x + Vec3::new(10.0, 0.0, 0.0)),
    );
    let n = t.n_vertices() as u32;
    let mut f = t.triangle_indices();
    f.extend(t.triangle_indices().iter().map(|tri| tri.map(|v| v + n)));
    let two = TriMesh::from_triangles(p, &f).unwrap();
    let comps = connected_components(&two.connectivity);
    assert_eq!(comps.count, 2);
    assert_eq!(comps.vertex_component[VertexId(0)], 0);
    assert_eq!(comps.vertex_component[VertexId(n)], 1);
    assert_eq!(genus(&two.connectivity), 2);
}

#[test]
fn quads_split_along_the_shorter_diagonal() {
    // |p1 p3| = 2 < |p0 p2| = 3: split 1-3.
    let p = vec![
        Vec3::new(0., 0., 0.),
        Vec3::new(2., -1., 0.),
        Vec3::new(3., 0., 0.),
        Vec3::new(2., 1., 0.),
    ];
    let mut f = Polygons::new();
    f.push(&[0, 1, 2, 3]);
    let m = build(p.clone(), &f, BuildOptions::default()).unwrap().mesh;
    assert_eq!(m.triangle_indices(), vec![[0, 1, 3], [1, 2, 3]]);
    // Rotate the labels: now the short diagonal joins corners 0 and 2.
    let mut f = Polygons::new();
    f.push(&[1, 2, 3, 0]);
    let m = build(p, &f, BuildOptions::default()).unwrap().mesh;
    assert_eq!(m.triangle_indices(), vec![[1, 2, 3], [1, 3, 0]]);
}

#[test]
fn ngons_are_ear_clipped_by_the_shortest_diagonal() {
    // A regular hexagon stretched along x: the shortest diagonals are near the x-extremes.
    let p: Vec<Vec3> = (0..6)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 6.0;
            Vec3::new(3.0 * a.cos(), a.sin(), 0.0)
        })
        .collect();
    let mut f = Polygons::new();
    f.push(&[0, 1, 2, 3, 4, 5]);
    let built = build(p, &f, BuildOptions::default()).unwrap();
    assert_eq!(built.mesh.n_faces(), 4);
    assert!(built
        .triangle_source
        .as_slice()
        .iter()
        .all(|&s| s == FaceId(0)));
    let area: f64 = face_areas(&built.mesh).as_slice().iter().sum();
    let expected = 3.0 * 3f64.sqrt() / 2.0 * 3.0; // hexagon area scaled by 3 in x
    assert!((area - expected).abs() < 1e-12, "{area} vs {expected}");
    assert!(face_normals(&built.mesh)
        .as_slice()
        .iter()
        .all(|n| (n.z - 1.0).abs() < 1e-12));
    check_invariants(&built.mesh.connectivity);
}

#[test]
fn submesh_maps_back_to_its_parent() {
    let body = load("data/makehuman/body_tpose.obj");
    let c = &body.connectivity;
    // Everything below the waist-ish plane y < -1 (legs and lower body).
    let faces: Vec<FaceId> = c
        .faces()
        .filter(|&f| body.face_points(f).iter().all(|p| p.y < -1.0))
        .collect();
    let sub = extract_faces(&body, &faces).unwrap();
    assert_eq!(sub.mesh.n_faces(), faces.len());
    assert_eq!(sub.face_parent, faces);
    for v in sub.mesh.connectivity.vertices() {
        assert_eq!(sub.mesh.positions[v], body.positions[sub.vertex_parent[v]]);
    }
    for (f, &pf) in sub.mesh.connectivity.faces().zip(&sub.face_parent) {
        let mapped = sub
            .mesh
            .connectivity
            .face_vertices(f)
            .map(|v| sub.vertex_parent[v]);
        assert_eq!(mapped, c.face_vertices(pf));
    }
    assert!(!boundary_loops(&sub.mesh.connectivity).is_empty());
    check_invariants(&sub.mesh.connectivity);
}

#[test]
fn upsample_matches_libigl_counts_and_keeps_original_vertices() {
    let body = load("data/makehuman/body_tpose.obj");
    let one = upsample(&body, 1).unwrap();
    assert_eq!(one.n_vertices(), 53_514);
    assert_eq!(one.n_faces(), 4 * body.n_faces());
    assert_eq!(
        &one.positions.as_slice()[..body.n_vertices()],
        body.positions.as_slice()
    );
    let area = |m: &TriMesh| face_areas(m).as_slice().iter().sum::<f64>();
    assert!((area(&one) - area(&body)).abs() < 1e-9 * area(&body));
    assert_eq!(genus(&one.connectivity), 0);
    let max_len = |m: &TriMesh| {
        edge_lengths(m)
            .as_slice()
            .iter()
            .cloned()
            .fold(0.0, f64::max)
    };
    assert!((max_len(&one) - 0.5 * max_len(&body)).abs() < 1e-12);
    let tights = load("data/makehuman/helper_tights_apose.obj");
    let two = upsample(&tights, 2).unwrap();
    let mut sizes: Vec<usize> = boundary_loops(&two.connectivity)
        .iter()
        .map(Vec::len)
        .collect();
    sizes.sort();
    assert_eq!(sizes, vec![48, 48, 104]);
    check_invariants(&two.connectivity);
}

fn same_bits(a: &TriMesh, b: &TriMesh) {
    assert_eq!(a.triangle_indices(), b.triangle_indices());
    for (p, q) in a.positions.as_slice().iter().zip(b.positions.as_slice()) {
        for k in 0..3 {
            assert_eq!(p[k].to_bits(), q[k].to_bits());
        }
    }
}

#[test]
fn obj_and_off_round_trip_bit_exactly() {
    let body = load("data/makehuman/body_tpose.obj");
    // Positions with full-precision digits (not the file's 6 decimals) and extreme magnitudes.
    let mut p: Vec<Vec3> = body
        .positions
        .as_slice()
        .iter()
        .map(|x| x * std::f64::consts::PI)
        .collect();
    let m = body.with_positions(p.clone()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Extreme magnitudes survive too (read back raw: such a triangle would be refused as degenerate).
    p[0] = Vec3::new(1e-300, -1.234_567_890_123_456_7e200, 5e-324);
    let raw = dir.path().join("raw.obj");
    obj::write_obj(&raw, &p, &m.triangle_indices()).unwrap();
    let back = io::read_mesh_file(&raw).unwrap();
    assert!(back
        .positions
        .iter()
        .zip(&p)
        .all(|(a, b)| (0..3).all(|k| a[k].to_bits() == b[k].to_bits())));
    std::fs::remove_file(&raw).unwrap();
    for name in ["a.obj", "a.off"] {
        let path = dir.path().join(name);
        io::write_trimesh(&path, &m).unwrap();
        same_bits(&m, &io::read_trimesh(&path).unwrap());
    }
    // No temporary files are left behind.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
}

#[test]
fn ply_files_have_the_declared_size_and_values() {
    let m = load("data/anny_lowpoly/notoes_collapse3pc.obj");
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("m.ply");
    ply::write_ply(
        &bin,
        m.positions.as_slice(),
        &m.triangle_indices(),
        ply::PlyEncoding::BinaryLittleEndian,
    )
    .unwrap();
    let bytes = std::fs::read(&bin).unwrap();
    let header_end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    assert_eq!(
        bytes.len() - header_end,
        24 * m.n_vertices() + 13 * m.n_faces()
    );
    let x0 = f64::from_le_bytes(bytes[header_end..header_end + 8].try_into().unwrap());
    assert_eq!(x0.to_bits(), m.positions[VertexId(0)].x.to_bits());
    let ascii = dir.path().join("m_ascii.ply");
    ply::write_ply(
        &ascii,
        m.positions.as_slice(),
        &m.triangle_indices(),
        ply::PlyEncoding::Ascii,
    )
    .unwrap();
    let text = std::fs::read_to_string(&ascii).unwrap();
    let body: Vec<&str> = text.split("end_header\n").nth(1).unwrap().lines().collect();
    assert_eq!(body.len(), m.n_vertices() + m.n_faces());
    let first: Vec<f64> = body[0].split(' ').map(|t| t.parse().unwrap()).collect();
    assert_eq!(first[1].to_bits(), m.positions[VertexId(0)].y.to_bits());
    assert_eq!(body[m.n_vertices()], {
        let t = m.triangle_indices()[0];
        format!("3 {} {} {}", t[0], t[1], t[2])
    });
}

#[test]
fn obj_reader_agrees_with_tobj_on_bundled_files() {
    for rel in [
        "data/makehuman/body_tpose.obj",
        "data/makehuman/helper_skirt_apose.obj",
        "data/anny_lowpoly/notoes_collapse10pc.obj",
    ] {
        let file = io::read_mesh_file(&repo(rel)).unwrap();
        let (models, _) = tobj::load_obj(
            repo(rel),
            &tobj::LoadOptions {
                triangulate: false,
                single_index: false,
                ..Default::default()
            },
        )
        .unwrap();
        // tobj renumbers vertices in order of first use per model; compare faces as position tuples.
        let mut theirs = Vec::new();
        for model in &models {
            let mesh = &model.mesh;
            let mut start = 0;
            let arities: Vec<usize> = if mesh.face_arities.is_empty() {
                vec![3; mesh.indices.len() / 3]
            } else {
                mesh.face_arities.iter().map(|&a| a as usize).collect()
            };
            for a in arities {
                let face: Vec<[f32; 3]> = mesh.indices[start..start + a]
                    .iter()
                    .map(|&i| {
                        let i = i as usize;
                        [
                            mesh.positions[3 * i],
                            mesh.positions[3 * i + 1],
                            mesh.positions[3 * i + 2],
                        ]
                    })
                    .collect();
                theirs.push(face);
                start += a;
            }
        }
        let ours: Vec<Vec<[f32; 3]>> = file
            .faces
            .iter()
            .map(|f| {
                f.iter()
                    .map(|&i| {
                        let p = file.positions[i as usize];
                        [p.x as f32, p.y as f32, p.z as f32]
                    })
                    .collect()
            })
            .collect();
        assert_eq!(ours.len(), theirs.len(), "{rel}: face count");
        assert!(ours == theirs, "{rel}: faces differ from tobj's");
    }
}

#[test]
fn obj_reader_keeps_uvs_and_groups() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.obj");
    std::fs::write(
        &path,
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\ng left\nf 1/1 2/2 3/3\ng right\nf -4/-4 -2/-2 -1/-1\n",
    )
    .unwrap();
    let file = io::read_mesh_file(&path).unwrap();
    assert_eq!(file.groups, vec!["default", "left", "right"]);
    assert_eq!(file.face_group, vec![1, 2]);
    assert_eq!(file.faces.face(1), &[0, 2, 3]);
    assert_eq!(file.face_uvs.face(1), &[0, 2, 3]);
    assert_eq!(file.uvs[2], [1.0, 1.0]);
    assert_eq!(file.face_line, vec![10, 12]);
    let m = io::read_trimesh(&path).unwrap();
    assert_eq!(m.n_faces(), 2);
    let bb = bounding_box(&m);
    assert_eq!((bb.min, bb.max), (Vec3::zeros(), Vec3::new(1., 1., 0.)));
}

#[test]
fn renumbering_keeps_the_connectivity() {
    let m = load("data/makehuman/helper_tights_apose.obj");
    let c = &m.connectivity;
    let (nv, nf) = (c.n_vertices() as u32, c.n_faces() as u32);
    // Reverse the vertices, rotate the faces.
    let vr: Vec<u32> = (0..nv).map(|v| nv - 1 - v).collect();
    let fr: Vec<u32> = (0..nf).map(|f| (f + 7) % nf).collect();
    let r = c.renumbered(&vr, &fr).unwrap();
    check_invariants(&r);
    for f in c.faces() {
        let mapped = c.face_vertices(f).map(|v| VertexId(vr[v.idx()]));
        assert_eq!(r.face_vertices(FaceId(fr[f.idx()])), mapped);
    }
    assert_eq!(boundary_loops(&r).len(), 3);
    // Not permutations: refused.
    assert!(c.renumbered(&vec![0; nv as usize], &fr).is_none());
    assert!(c.renumbered(&vr, &fr[1..]).is_none());
}

#[test]
fn ply_files_read_back_exactly_in_both_encodings() {
    let body = load("data/makehuman/body_apose.obj");
    let dir = tempfile::tempdir().unwrap();
    for (name, enc) in [
        ("b.ply", ply::PlyEncoding::BinaryLittleEndian),
        ("a.ply", ply::PlyEncoding::Ascii),
    ] {
        let p = dir.path().join(name);
        ply::write_ply(&p, body.positions.as_slice(), &body.triangle_indices(), enc).unwrap();
        let back = io::read_trimesh(&p).unwrap();
        assert_eq!(
            back.positions.as_slice(),
            body.positions.as_slice(),
            "{name}"
        );
        assert_eq!(back.triangle_indices(), body.triangle_indices(), "{name}");
    }
}

#[test]
fn ply_with_other_types_and_elements_and_bad_ply_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("q.ply");
    // float coordinates, an extra vertex property, a quad, an extra element.
    std::fs::write(
        &p,
        "ply\nformat ascii 1.0\ncomment a quad\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 1\nproperty list uchar uint vertex_indices\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n0 1\n",
    )
    .unwrap();
    let m = io::read_trimesh(&p).unwrap();
    assert_eq!((m.n_vertices(), m.n_faces()), (4, 2));
    let cases = [
        ("nothing\n", "first line"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n", "lacks x, y or z"),
        ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", ":13: face f0 corner 2 refers to vertex index 7"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 zero 0\n", ":8: invalid number"),
        ("ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n\0\0", "ends before"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n", "unknown type"),
    ];
    for (text, want) in cases {
        std::fs::write(&p, text).unwrap();
        let e = io::read_trimesh(&p).unwrap_err().to_string();
        assert!(e.contains(want), "{want:?} not in {e:?}");
    }
}
