//! `trials`: fly policies over test maps headless and write the thesis's tables and figures
//! (see `kestrel::cli` for the flags).

fn main() -> anyhow::Result<()> {
    kestrel::cli::trials_main(&kestrel::systems::learned::with_learned_policies)
}
