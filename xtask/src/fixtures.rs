//! `cargo xtask fixtures [--check]`: writes the synthetic pilot logs
//! `fixtures/pilot_train.csv` and `fixtures/pilot_heldout.csv` from their seeds, or, with
//! `--check`, fails when the committed files differ from what the generator writes.

use hilcps_dynamics::Fixture;

/// Runs the subcommand with its arguments.
pub fn run(args: &[String]) -> Result<(), String> {
    let check = match args {
        [] => false,
        [flag] if flag == "--check" => true,
        _ => return Err("usage: cargo xtask fixtures [--check]".into()),
    };
    let dir = crate::workspace_root().join("fixtures");
    let mut stale = Vec::new();
    for fixture in Fixture::ALL {
        let (text, rejected) = fixture.generate();
        let path = dir.join(fixture.file_name());
        if check {
            let committed = std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            if committed != text.as_bytes() {
                stale.push(fixture.file_name());
            } else {
                println!("fixtures: {} is up to date", fixture.file_name());
            }
        } else {
            std::fs::write(&path, &text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            println!(
                "fixtures: wrote {} ({} trials, {} rejected for entering the obstacle)",
                fixture.file_name(),
                fixture.trials(),
                rejected
            );
        }
    }
    if stale.is_empty() {
        Ok(())
    } else {
        let verb = if stale.len() == 1 { "differs" } else { "differ" };
        Err(format!(
            "fixtures/{} {verb} from the generator's output; run `cargo xtask fixtures` and commit the result",
            stale.join(", fixtures/")
        ))
    }
}
