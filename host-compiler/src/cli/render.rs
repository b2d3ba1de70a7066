//! `shieldc render`: pictures of a shield.
//!
//! * `shieldc render dfa '<formula>' -o dfa.svg` draws the bad-prefix DFA:
//!   DOT piped through Graphviz's `dot -Tsvg` when it is installed, the DOT
//!   text otherwise (or when the output ends in `.dot`).
//! * `shieldc render heatmap --model M --formula F --x VAR --y VAR -o w.svg`
//!   draws a grid model's winning region as an SVG heat map (`plotters`):
//!   each cell `(x, y)` is coloured by the fraction of reachable product
//!   states with that position that are winning, or with `--pmax` by the
//!   largest lower bound of `Pmax[G !bad]` among them. Cells without a
//!   reachable state are grey.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use miette::{miette, IntoDiagnostic, Report};
use plotters::prelude::*;

use host_compiler::ltl;
use host_compiler::synth::{self, Options};

use super::synth_inputs::{quant_options, Bars, Inputs, QuantArgs};

/// Arguments of `shieldc render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Draw the bad-prefix DFA of a formula.
    Dfa {
        /// The safety formula.
        formula: String,
        /// Output file (`.svg` through Graphviz when installed, else DOT).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Draw the winning region (or Pmax) of a grid model as a heat map.
    Heatmap {
        #[command(flatten)]
        inputs: Inputs,
        #[command(flatten)]
        quant: QuantArgs,
        /// The model variable on the horizontal axis.
        #[arg(long)]
        x: String,
        /// The model variable on the vertical axis.
        #[arg(long)]
        y: String,
        /// Colour by the safety probability instead of the winning fraction.
        #[arg(long)]
        pmax: bool,
        /// Output SVG file.
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// Runs `shieldc render`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    match args.what {
        What::Dfa { formula, output } => render_dfa(&formula, &output),
        What::Heatmap {
            inputs,
            quant,
            x,
            y,
            pmax,
            output,
        } => render_heatmap(&inputs, &quant, &x, &y, pmax, &output),
    }
}

fn render_dfa(formula: &str, output: &Path) -> miette::Result<ExitCode> {
    let dfa = ltl::compile(formula)?;
    let dot = ltl::export::to_dot(&dfa, formula);
    let wants_svg = output.extension().is_some_and(|e| e == "svg");
    if wants_svg {
        match dot_to_svg(&dot) {
            Some(svg) => {
                std::fs::write(output, svg).into_diagnostic()?;
                println!("wrote {} ({} states)", output.display(), dfa.num_states);
                return Ok(ExitCode::SUCCESS);
            }
            None => {
                let dot_path = output.with_extension("dot");
                std::fs::write(&dot_path, &dot).into_diagnostic()?;
                eprintln!(
                    "Graphviz `dot` is not installed: wrote the DOT text to {} instead",
                    dot_path.display()
                );
                return Ok(ExitCode::SUCCESS);
            }
        }
    }
    std::fs::write(output, &dot).into_diagnostic()?;
    println!("wrote {} ({} states)", output.display(), dfa.num_states);
    Ok(ExitCode::SUCCESS)
}

/// `dot -Tsvg` on `dot_text`, or `None` when Graphviz is missing or fails.
fn dot_to_svg(dot_text: &str) -> Option<Vec<u8>> {
    let mut child = Command::new("dot")
        .arg("-Tsvg")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    child.stdin.take()?.write_all(dot_text.as_bytes()).ok()?;
    let out = child.wait_with_output().ok()?;
    out.status.success().then_some(out.stdout)
}

/// One cell of the heat map: how many product states, how many winning,
/// the best value.
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    states: u32,
    winning: u32,
    best: f64,
}

fn render_heatmap(
    inputs: &Inputs,
    quant: &QuantArgs,
    xvar: &str,
    yvar: &str,
    pmax: bool,
    output: &Path,
) -> miette::Result<ExitCode> {
    let loaded = inputs.load(&ltl::CompileOptions::default())?;
    let mdp = &loaded.mdp;
    let vals = mdp
        .valuations
        .as_ref()
        .ok_or_else(|| miette!("the model has no variable valuations (use a PRISM model)"))?;
    let var = |name: &str| {
        vals.names.iter().position(|n| n == name).ok_or_else(|| {
            miette!(
                "the model has no variable `{name}`; its variables are {}",
                vals.names.join(", ")
            )
        })
    };
    let (xi, yi) = (var(xvar)?, var(yvar)?);
    let nv = vals.names.len();
    let options = Options {
        quant: quant_options(quant, pmax),
    };
    let syn =
        synth::synthesize(mdp, &loaded.dfa, &options, &mut Bars::new()).map_err(Report::new)?;
    let value_of = |s: u32, i: usize| vals.values[s as usize * nv + i];
    let (mut x0, mut x1, mut y0, mut y1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
    for s in 0..mdp.num_states {
        let (x, y) = (value_of(s, xi), value_of(s, yi));
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return Err(miette!("the model has no states"));
    }
    let (w, h) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    if w * h > 4_000_000 {
        return Err(miette!("a {w}×{h} grid is too large to draw"));
    }
    let mut cells = vec![Cell::default(); w * h];
    let p = &syn.product;
    for i in 0..p.num_states() as usize {
        let s = p.model_state[i];
        let cx = (value_of(s, xi) - x0) as usize;
        let cy = (value_of(s, yi) - y0) as usize;
        let cell = &mut cells[cy * w + cx];
        cell.states += 1;
        cell.winning += syn.winning.winning[i] as u32;
        let v = syn.quant.as_ref().map_or(0.0, |q| q.state_lo[i]);
        cell.best = cell.best.max(v);
    }
    draw_heatmap(&cells, w, h, pmax, output)
        .map_err(|e| miette!("cannot draw {}: {e}", output.display()))?;
    let winning_cells = cells.iter().filter(|c| c.winning > 0).count();
    println!(
        "wrote {} ({w}×{h} cells, {winning_cells} with a winning state)",
        output.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Red (0) to green (1).
fn colour(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    RGBColor((220.0 * (1.0 - v)) as u8 + 20, (180.0 * v) as u8 + 40, 60)
}

fn draw_heatmap(
    cells: &[Cell],
    w: usize,
    h: usize,
    pmax: bool,
    output: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let size = (800 / w.max(h)).clamp(2, 40) as i32;
    let (pw, ph) = (w as i32 * size, h as i32 * size);
    let root = SVGBackend::new(output, (pw as u32, ph as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    for cy in 0..h {
        for cx in 0..w {
            let c = cells[cy * w + cx];
            let fill = if c.states == 0 {
                RGBColor(200, 200, 200)
            } else if pmax {
                colour(c.best)
            } else {
                colour(c.winning as f64 / c.states as f64)
            };
            // y grows upwards in the picture, as on a map.
            let top = ph - (cy as i32 + 1) * size;
            let left = cx as i32 * size;
            root.draw(&Rectangle::new(
                [(left, top), (left + size - 1, top + size - 1)],
                fill.filled(),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}
