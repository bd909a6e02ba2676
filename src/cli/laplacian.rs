//! `darts laplacian` and `darts convert`.

use std::path::Path;

use darts::demo::stage_laplacian;
use darts::io::atomic::{check_files, Transaction};
use darts::io::{self, ply};
use darts::mesh::MassKind;

/// Writes L to `output` and, with `mass`, M to `mass`: both files or neither.
pub fn run(mesh: &Path, output: &Path, mass: Option<&Path>, kind: MassKind) -> darts::Result<()> {
    let mut outputs = vec![("-o/--output", output)];
    outputs.extend(mass.map(|p| ("--mass", p)));
    check_files(&outputs, &[("MESH", mesh)])?;
    let mut tx = Transaction::new();
    stage(&mut tx, mesh, output, mass, kind)?;
    tx.commit()?;
    Ok(())
}

/// Stages in `tx` what [`run`] writes ([`darts::demo::stage_laplacian`]), and prints it.
fn stage(
    tx: &mut Transaction,
    mesh: &Path,
    output: &Path,
    mass: Option<&Path>,
    kind: MassKind,
) -> darts::Result<()> {
    let m = io::read_trimesh(mesh)?;
    let staged = stage_laplacian(tx, &m, output, mass.map(|p| (p, kind)))?;
    println!(
        "wrote {} ({}x{}, {} entries)",
        output.display(),
        staged.size,
        staged.size,
        staged.entries
    );
    if let Some(path) = mass {
        println!("wrote {} ({kind:?} mass matrix)", path.display());
    }
    Ok(())
}

pub fn convert(input: &Path, output: &Path, ascii: bool) -> darts::Result<()> {
    check_files(&[("OUTPUT", output)], &[("INPUT", input)])?;
    let m = io::read_trimesh(input)?;
    if ascii && io::Format::of(output)? == io::Format::Ply {
        ply::write_ply(
            output,
            m.positions.as_slice(),
            &m.triangle_indices(),
            ply::PlyEncoding::Ascii,
        )?;
    } else {
        io::write_trimesh(output, &m)?;
    }
    println!(
        "wrote {} ({} vertices, {} triangles)",
        output.display(),
        m.n_vertices(),
        m.n_faces()
    );
    Ok(())
}
