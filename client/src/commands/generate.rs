//! `taskspace generate`: writes a seeded layout of a kind and adds its reference (start cost,
//! best minimum found) to a reference file.

use crate::cli::GenerateCommand;
use crate::{generate, output};

/// Writes the layout to `--out` and its reference to `--reference` (both checked first).
pub fn exec(args: GenerateCommand) -> anyhow::Result<()> {
    let GenerateCommand {
        kind,
        objects,
        coverage,
        seed,
        out,
        reference,
    } = args;
    output::check_file(&out, false)?;
    output::check_file(&reference, false)?;
    let layout = generate::Layout {
        kind,
        objects,
        coverage,
        seed,
    };
    generate::write(&layout, &out, &reference)?;
    Ok(())
}
