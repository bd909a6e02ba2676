//! `darts laplacian` and `darts convert`.

use std::path::Path;

use darts::io::atomic::{check_outputs, Transaction};
use darts::io::{self, mtx::encode_matrix_market, ply};
use darts::mesh::{cotan_laplacian, mass_matrix, MassKind};

/// Writes L to `output` and, with `mass`, M to `mass`: both files or neither.
pub fn run(mesh: &Path, output: &Path, mass: Option<&Path>, kind: MassKind) -> darts::Result<()> {
    let mut outputs = vec![("-o/--output", output)];
    outputs.extend(mass.map(|p| ("--mass", p)));
    check_outputs(&outputs)?;
    let mut tx = Transaction::new();
    stage(&mut tx, mesh, output, mass, kind)?;
    tx.commit()?;
    Ok(())
}

/// Stages in `tx` what [`run`] writes, and prints it.
pub fn stage(
    tx: &mut Transaction,
    mesh: &Path,
    output: &Path,
    mass: Option<&Path>,
    kind: MassKind,
) -> darts::Result<()> {
    let m = io::read_trimesh(mesh)?;
    let l = cotan_laplacian(&m);
    let mass_matrix = mass.map(|_| mass_matrix(&m, kind));
    tx.write(output, |w| encode_matrix_market(w, &l))?;
    if let (Some(path), Some(mm)) = (mass, &mass_matrix) {
        tx.write(path, |w| encode_matrix_market(w, mm))?;
    }
    println!(
        "wrote {} ({}x{}, {} entries)",
        output.display(),
        l.nrows(),
        l.ncols(),
        l.compute_nnz()
    );
    if let Some(path) = mass {
        println!("wrote {} ({kind:?} mass matrix)", path.display());
    }
    Ok(())
}

pub fn convert(input: &Path, output: &Path, ascii: bool) -> darts::Result<()> {
    check_outputs(&[("OUTPUT", output)])?;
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
