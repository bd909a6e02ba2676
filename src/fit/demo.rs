//! The fits of `darts demo`: a longer flared skirt, a top with three-quarter sleeves and a lower
//! neckline, wide-leg trousers, each fitted to reshaped lines of its template over the bundled
//! body.

use std::path::{Path, PathBuf};

use super::collision::project_out;
use super::files::stage_target_lines;
use super::from_files::{fit_targets_into, FitFiles};
use super::picture::fits_picture;
use super::variations::reshape_line;
use super::{Fit, FitError, FitOptions};
use crate::io::atomic::Transaction;
use crate::io::FileError;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::query::SurfaceQuery;
use crate::render::encode_png;
use crate::template::{Category, Template, TemplateError};

/// The demo's garments: folder name and category.
pub const DEMO_FITS: [(&str, Category); 3] = [
    ("flared-skirt", Category::Skirt),
    ("three-quarter-sleeve-top", Category::LongSleeveUpper),
    ("wide-leg-trousers", Category::LongPants),
];

/// One fit of [`demo_fits`].
pub struct DemoFit {
    /// The folder name (e.g. `flared-skirt`).
    pub name: &'static str,
    /// The category.
    pub category: Category,
    /// The folder holding `targets.json` and the outputs of [`super::fit_files`].
    pub output: PathBuf,
    /// The fit.
    pub fit: Fit,
}

/// How much wider the demo's skirt hem is than the template's: an A-line flare (at 1.3 the hem is
/// barely wider than the thighs under the skirt, which then comes out barrel-shaped).
pub const DEMO_HEM_WIDENING: f64 = 1.6;

/// The demo's target lines for template `t` of the library folder `library`:
/// [`loosened_targets`] with the skirt's hem [`DEMO_HEM_WIDENING`] times as wide.
///
/// # Errors
/// The errors of [`loosened_targets`].
pub fn demo_targets(t: &Template, library: &Path) -> crate::Result<Vec<FeatureLine>> {
    loosened_targets(t, library, DEMO_HEM_WIDENING)
}

/// Loosened target lines for template `t` of the library folder `library`: skirts get a hem
/// `hem_widening` times as wide and 1.5 dm lower; the long-sleeve upper a wider, lower neck and
/// waist and wrists widened and raised towards the short-sleeve lines of the body (three-quarter
/// sleeves); other categories widened ankles.
///
/// # Errors
/// A [`TemplateError::Invalid`] when `t` lacks a line this reshapes; the errors of
/// [`crate::template::load_body_lines`] for the long-sleeve upper.
pub fn loosened_targets(
    t: &Template,
    library: &Path,
    hem_widening: f64,
) -> crate::Result<Vec<FeatureLine>> {
    let up = Vec3::y();
    let category = t.category;
    let line = |n: &str| {
        t.line(n)
            .cloned()
            .ok_or_else(|| TemplateError::Invalid(format!("{category} has no line {n}")))
    };
    Ok(match category {
        Category::Skirt => vec![
            line("waist")?,
            reshape_line(&line("hem")?, up, hem_widening, Vec3::new(0.0, -1.5, 0.0)),
        ],
        Category::LongSleeveUpper => {
            let lines = crate::template::load_body_lines(library)?;
            let mut out = vec![
                reshape_line(&line("neck")?, up, 1.12, Vec3::new(0.0, -0.25, 0.1)),
                reshape_line(&line("waist")?, up, 1.08, Vec3::new(0.0, -0.8, 0.0)),
            ];
            for side in ["L", "R"] {
                let wrist = line(&format!("wrist_{side}"))?;
                let name = format!("short_sleeve_{side}");
                let upper = &lines
                    .get(&name)
                    .ok_or_else(|| TemplateError::Invalid(format!("the body has no line {name}")))?
                    .line;
                let shift = (upper.centroid() - wrist.centroid()) * 0.3;
                out.push(reshape_line(&wrist, up, 1.35, shift));
            }
            out
        }
        _ => vec![
            line("waist")?,
            reshape_line(&line("ankle_L")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
            reshape_line(&line("ankle_R")?, up, 1.7, Vec3::new(0.0, -0.3, 0.0)),
        ],
    })
}

/// `lines` with every point that lies closer to the body than `level` (or inside it) moved along
/// the signed distance's gradient onto the surface at `level`: a widened, lowered line must not
/// sink into the hips, where no garment can follow it.
///
/// # Errors
/// When the body cannot be queried.
pub fn lift_out_of(
    body: &SurfaceQuery,
    mut lines: Vec<FeatureLine>,
    level: f64,
) -> Result<Vec<FeatureLine>, FitError> {
    for line in &mut lines {
        let keep = vec![false; line.points.len()];
        project_out(body, &mut line.points, &keep, -level, level, 12)?;
    }
    Ok(lines)
}

/// Runs the fits of [`DEMO_FITS`] with the bundled data under `root` (`data/templates`,
/// `data/makehuman/body_apose.obj`) and default [`FitOptions`], the targets of [`demo_targets`]
/// lifted out of the body ([`lift_out_of`]): one folder per fit in `dir`
/// (`targets.json` and the outputs of [`super::fit_files`]) and the overview `dir/fits.png`, all
/// staged in `tx` (committed by the caller). Returns the
/// fits and the overview's path. `progress` is called with the category, the iteration and the
/// energy during each fit.
///
/// # Errors
/// A [`FileError`] when a file cannot be read or written; the errors of [`demo_targets`] and
/// [`super::fit_files`].
pub fn demo_fits(
    tx: &mut Transaction,
    root: &Path,
    dir: &Path,
    progress: Option<&(dyn Fn(Category, usize, f64) + Sync)>,
) -> crate::Result<(Vec<DemoFit>, PathBuf)> {
    let library = root.join("data/templates");
    let body_path = root.join("data/makehuman/body_apose.obj");
    let body = crate::io::read_trimesh(&body_path)?;
    let body_query = SurfaceQuery::new(&body)?;
    let clearance = FitOptions::default().clearance;
    let mut fits = Vec::with_capacity(DEMO_FITS.len());
    let mut targets = Vec::with_capacity(DEMO_FITS.len());
    for (name, category) in DEMO_FITS {
        let t = Template::load(&library, category)?;
        let lines = lift_out_of(&body_query, demo_targets(&t, &library)?, 2.0 * clearance)?;
        let out = dir.join(name);
        tx.create_dir_all(&out)?;
        let lines_path = out.join("targets.json");
        stage_target_lines(tx, &lines_path, &lines)?;
        let files = FitFiles::new(
            category,
            library.clone(),
            lines_path,
            body_path.clone(),
            out.clone(),
        );
        let tick = |k: usize, e: f64| {
            if let Some(p) = progress {
                p(category, k, e);
            }
        };
        let fit = fit_targets_into(tx, &files, &lines, &FitOptions::default(), Some(&tick))?;
        fits.push(DemoFit {
            name,
            category,
            output: out,
            fit,
        });
        targets.push(lines);
    }
    let panels: Vec<_> = fits
        .iter()
        .zip(&targets)
        .map(|(f, lines)| (f.name, &f.fit.template.mesh, lines.as_slice()))
        .collect();
    let overview = dir.join("fits.png");
    let picture = fits_picture(&body, &panels);
    tx.write_bytes(
        &overview,
        &encode_png(&picture).map_err(|e| FileError::io(&overview, e))?,
    )?;
    Ok((fits, overview))
}
