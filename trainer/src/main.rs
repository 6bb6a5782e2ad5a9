//! The `glider` command line.
use clap::{Parser, Subcommand};

mod cli;

/// Learned gliding and perching: simulate, train, evaluate, export.
#[derive(Debug, Parser)]
#[command(name = "glider", version, about)]
struct Cli {
    /// Overwrite output files that exist (without it, every command refuses
    /// to replace a file it did not create in this run, before any work).
    #[arg(long, global = true)]
    force: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly a torque schedule open-loop and write the trajectory CSV.
    Simulate(cli::simulate::SimulateArgs),
    /// Draw a figure (SVG or PNG) of a flight or of a training run's landings.
    Plot(cli::plot::PlotArgs),
    /// Train a policy with Racer / ReF-ER and export it.
    Train(cli::train::TrainArgs),
    /// Clone optimal-control solutions (`glider oc`) into a policy file (behaviour cloning).
    Imitate(cli::imitate::ImitateArgs),
    /// Fly a policy file deterministically and report x_T, θ_T, T, E.
    Eval(cli::eval::EvalArgs),
    /// Summarise training runs: time to the figure, learning curves.
    Study(cli::study::StudyArgs),
    /// Fly a policy from many starts on perturbed models (paper Fig. 4).
    Robustness(cli::robustness::RobustnessArgs),
    /// Optimal control with IPOPT (cargo feature `oc`): the fastest or cheapest landing.
    Oc(cli::oc::OcArgs),
    /// Write a policy file as a C array or a Rust static for firmware.
    Export(cli::export::ExportArgs),
    /// The (rho*, beta) study (paper Fig. 3): plan, run locally or as a Slurm job array, collect.
    Sweep(cli::sweep::SweepArgs),
    /// The flight controller in the loop over a serial link: fly, upload a policy, status.
    Hil(cli::hil::HilArgs),
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            // One `error:` line, as for every other refusal (clap's own
            // message without its usage and help hints), exit 2.
            let text = e.render().to_string();
            let line = text
                .lines()
                .find(|l| l.starts_with("error:"))
                .unwrap_or("error: invalid arguments")
                .to_string();
            let tip = text
                .lines()
                .find_map(|l| l.trim().strip_prefix("tip: "))
                .map(|t| format!(" ({t})"))
                .unwrap_or_default();
            eprintln!("{line}{tip}");
            std::process::exit(2);
        }
    };
    trainer::fsio::set_force(cli.force);
    let result = match cli.command {
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Plot(a) => cli::plot::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Imitate(a) => cli::imitate::run(a),
        Command::Study(a) => cli::study::run(a),
        Command::Robustness(a) => cli::robustness::run_cli(a),
        Command::Oc(a) => cli::oc::run(a),
        Command::Export(a) => cli::export::run(a),
        Command::Sweep(a) => cli::sweep::run_cli(a),
        Command::Hil(a) => cli::hil::run(a),
    };
    if let Err(e) = result {
        // A reader that closed the pipe (`glider study … | head`) has what
        // it wanted: every command writes its files before it prints, and
        // prints with `writeln!(stdout)?` so that the error arrives here.
        let closed_pipe = e.chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        });
        if closed_pipe {
            std::process::exit(0);
        }
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}
