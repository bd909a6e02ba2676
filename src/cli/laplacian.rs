//! `darts laplacian` and `darts convert`.

use std::path::Path;

use darts::io::{self, mtx::write_matrix_market, ply};
use darts::mesh::{cotan_laplacian, mass_matrix, MassKind};

/// Mass matrix kind on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum MassArg {
    /// Mixed Voronoi (libigl's default).
    Voronoi,
    /// A third of each triangle per corner.
    Barycentric,
}

pub fn run(mesh: &Path, output: &Path, mass: Option<&Path>, kind: MassArg) -> darts::Result<()> {
    let m = io::read_trimesh(mesh)?;
    let l = cotan_laplacian(&m);
    write_matrix_market(output, &l)?;
    println!(
        "wrote {} ({}x{}, {} entries)",
        output.display(),
        l.nrows(),
        l.ncols(),
        l.compute_nnz()
    );
    if let Some(path) = mass {
        let kind = match kind {
            MassArg::Voronoi => MassKind::Voronoi,
            MassArg::Barycentric => MassKind::Barycentric,
        };
        write_matrix_market(path, &mass_matrix(&m, kind))?;
        println!("wrote {} ({kind:?} mass matrix)", path.display());
    }
    Ok(())
}

pub fn convert(input: &Path, output: &Path, ascii: bool) -> darts::Result<()> {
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
