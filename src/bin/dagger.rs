//! `dagger`: DAgger as one command, the loop of [`kestrel::dagger`] (see its docs for the
//! rounds, the validation suite and `chosen.json`).
//!
//! An interrupted run resumes where it stopped with `--resume --out DIR`; `--resume --rounds N`
//! extends a run to N rounds, and `--scene` or `--round-iterations` with it change those of
//! the added rounds only. `--bc-data` and `--bc-model` make an existing session and trained run round 0, so DAgger can start from a
//! behaviour-cloning run made with `record` and `train`.

use clap::Parser;

use kestrel::dagger::DaggerArgs;

/// Train a student by DAgger: behaviour cloning, then rounds of student flights labelled by
/// the teacher.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    dagger: DaggerArgs,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse().dagger;
    kestrel::learn::keep_freed_memory();
    kestrel::learn::set_backend(args.backend)?;
    let settings = args.settings()?;
    kestrel::dagger::run(&settings, &args.out)
}
