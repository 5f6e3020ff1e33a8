//! `swarmbridge frames RECORDING --episode E --steps a,b,c --out FILE.svg`: a row of top-down
//! frames of one episode of a recording at the chosen decision steps, to scale, each with the
//! trails since the previous one, and a legend (the paper's Fig. 3; `swarmbridge_viz::svg`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use swarmbridge_viz::{StripBuilder, View, Wanted, svg};

use crate::commands::audit::open;

/// Arguments of `swarmbridge frames`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording (JSON lines) written by `swarmbridge run --record` or `sb-world --record`.
    recording: PathBuf,
    /// The arena of the episode.
    #[arg(long, default_value_t = 0)]
    arena: u16,
    /// The episode of that arena, from 0.
    #[arg(long)]
    episode: u32,
    /// Decision steps to draw, comma-separated (each at its last frame).
    #[arg(long, value_delimiter = ',', required = true, num_args = 1..)]
    steps: Vec<usize>,
    /// The SVG file to write.
    #[arg(long)]
    out: PathBuf,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let recording = open(&args.recording)?;
    let view = View::new(&recording.header).context("designing the recording's UAV model")?;
    let mut strip = StripBuilder::new(Wanted::Steps(args.steps.clone()));
    let mut frames = 0;
    for frame in recording {
        let frame = frame.with_context(|| format!("reading {}", args.recording.display()))?;
        if (frame.arena, frame.episode) == (args.arena, args.episode) {
            strip.push(&view, &frame);
            frames += 1;
        }
    }
    if frames == 0 {
        bail!(
            "{} has no frame of arena {} episode {}",
            args.recording.display(),
            args.arena,
            args.episode
        );
    }
    let panels = strip.finish(&view).with_context(|| {
        format!(
            "arena {} episode {} of {}",
            args.arena,
            args.episode,
            args.recording.display()
        )
    })?;
    std::fs::write(
        &args.out,
        svg::strip(&view, &svg::title(&view, &panels), &panels),
    )
    .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "{} frames of arena {} episode {} in {}",
        panels.len(),
        args.arena,
        args.episode,
        args.out.display()
    );
    Ok(())
}
