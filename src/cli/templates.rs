//! `darts templates`: build, render and list the garment template library.

use std::path::PathBuf;
use std::str::FromStr;

use super::ranges;
use clap::Subcommand;
use darts::template::collar::{add_collar, CollarOptions};
use darts::template::{build_library, picture::render_library, spec::Spec, Category, Template};

/// What to do with the library.
#[derive(Subcommand, Debug)]
pub enum TemplatesAction {
    /// Generate the 13 body lines and the nine templates from the spec (byte-identical on rerun).
    Build {
        /// The declarative spec.
        #[arg(long, default_value = "data/templates/spec.json", value_parser = super::InputPath)]
        spec: PathBuf,
        /// Output folder.
        #[arg(short, long, default_value = "data/templates")]
        output: PathBuf,
    },
    /// Render all templates with their feature lines (black) and seams (red) into one PNG.
    Render {
        /// Template library folder (`--dir` is an older name).
        #[arg(long, alias = "dir", default_value = "data/templates", value_parser = super::InputPath)]
        library: PathBuf,
        /// The body drawn underneath.
        #[arg(long, default_value = "data/makehuman/body_apose.obj", value_parser = super::InputPath)]
        body: PathBuf,
        /// Output PNG.
        #[arg(short, long, default_value = "docs/templates.png")]
        output: PathBuf,
    },
    /// Grow a collar strip from a template's neck line (the old neck becomes the seam `collar`).
    AddCollar {
        /// Template library folder, or a folder written by `darts fit` (`--dir` is an older name).
        #[arg(long, alias = "dir", default_value = "data/templates", value_parser = super::InputPath)]
        library: PathBuf,
        /// Garment category (one with a neck line, e.g. long-sleeve-upper).
        #[arg(long)]
        category: String,
        /// Rise of the collar along +Y, template units (dm).
        #[arg(long, default_value_t = CollarOptions::default().height, value_parser = ranges::positive)]
        height: f64,
        /// Rows of quads.
        #[arg(long, default_value_t = CollarOptions::default().rows, value_parser = ranges::parts)]
        rows: usize,
        /// Outward lean per unit of rise (0: straight up).
        #[arg(long, default_value_t = CollarOptions::default().flare, value_parser = ranges::non_negative)]
        flare: f64,
        /// Output folder (gets `<category>.obj` and `<category>.json`).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Print each template's vertex count and its lines' lengths.
    List {
        /// Template library folder (`--dir` is an older name).
        #[arg(long, alias = "dir", default_value = "data/templates", value_parser = super::InputPath)]
        library: PathBuf,
    },
}

/// Runs one action.
pub fn run(action: &TemplatesAction) -> darts::Result<()> {
    match action {
        TemplatesAction::Build { spec, output } => {
            darts::io::atomic::check_files(
                &[("-o/--output", output.as_path())],
                &[("--spec", spec.as_path())],
            )?;
            let spec = Spec::from_file(spec)?;
            let library = build_library(&spec)?;
            library.save(output)?;
            for t in &library.templates {
                print_template(t);
            }
            println!(
                "wrote {} templates to {}",
                library.templates.len(),
                output.display()
            );
            Ok(())
        }
        TemplatesAction::Render {
            library,
            body,
            output,
        } => {
            darts::io::atomic::check_files(
                &[("-o/--output", output.as_path())],
                &[("--library", library.as_path()), ("--body", body.as_path())],
            )?;
            let templates = Template::load_all(library)?;
            let body = darts::io::read_trimesh(body)?;
            let img = render_library(&templates, Some(&body), 3, 360);
            let bytes =
                darts::render::encode_png(&img).map_err(|e| darts::io::FileError::io(output, e))?;
            let mut tx = darts::io::atomic::Transaction::new();
            tx.write_bytes(output, &bytes)?;
            tx.commit()?;
            println!("wrote {}", output.display());
            Ok(())
        }
        TemplatesAction::AddCollar {
            library,
            category,
            height,
            rows,
            flare,
            output,
        } => {
            darts::io::atomic::check_files(
                &[("-o/--output", output.as_path())],
                &[("--library", library.as_path())],
            )?;
            let template = Template::load(library, Category::from_str(category)?)?;
            let options = CollarOptions {
                height: *height,
                rows: *rows,
                flare: *flare,
            };
            let collared = add_collar(&template, &options)?;
            collared.save(output)?;
            print_template(&collared);
            println!(
                "added a {} dm collar ({} rows, {} new vertices) to {}; wrote {}",
                height,
                rows,
                collared.mesh.n_vertices() - template.mesh.n_vertices(),
                template.category,
                output.display()
            );
            Ok(())
        }
        TemplatesAction::List { library } => {
            for t in Template::load_all(library)? {
                print_template(&t);
            }
            Ok(())
        }
    }
}

fn print_template(t: &Template) {
    let lines: Vec<String> = t
        .lines
        .iter()
        .map(|l| format!("{} {} pts {:.3} dm", l.name, l.n_points(), l.arc_length()))
        .collect();
    println!(
        "{:<20} {:>5} vertices {:>5} triangles  {} seams {} springs  lines: {}",
        t.category.name(),
        t.mesh.n_vertices(),
        t.mesh.n_faces(),
        t.seams.len(),
        t.springs.len(),
        lines.join(", ")
    );
}
