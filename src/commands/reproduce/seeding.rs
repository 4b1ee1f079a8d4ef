//! The committed seeding study (`studies/seeding`), read back and rendered.

use std::fmt::Write as _;
use std::path::Path;

/// The committed study as its type, or why it could not be read.
pub(super) type Seeding = std::result::Result<crate::commands::SeedingSummary, String>;

/// Where the study lies, in the source tree.
const NAME: &str = "studies/seeding/summary.json";

/// The committed seeding study (`dexplore seeding-study`, ~40 min: too long for this run), read
/// from the source tree whatever the working directory.
pub(super) fn read() -> Seeding {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(NAME);
    std::fs::read_to_string(&path).map_err(|e| e.to_string()).and_then(|t| {
        serde_json::from_str::<crate::commands::SeedingSummary>(&t).map_err(|e| format!("unreadable ({e})"))
    })
}

/// Its section of the report.
pub(super) fn render(read: &Seeding, s: &mut String) {
    let name = NAME;
    let v = match read {
        Ok(v) => v,
        Err(why) => {
            writeln!(s, "\n### Seeding benefit\n\nNo usable `{name}` here ({why}): run `dexplore seeding-study`.").ok();
            return;
        }
    };
    let or_dash = |x: Option<f64>, digits: usize| x.map_or("–".to_string(), |x| format!("{x:.digits$}"));
    writeln!(
        s,
        "\n### Seeding benefit (`studies/seeding`, from `dexplore seeding-study`, not re-run here; its default guess predates the direct method)\n\n\
         {} REDIESTRO RRODM problems (lines from home to home + d, d uniform in a 0.3 m ball, fixed by seed {}, \
         kept where RROKM follows them), each solved from the default guess and from GPU seeds (scorer: {}).\n\n\
         | guess | converged | median seconds | median Newton iterations |\n|---|---|---|---|\n\
         | default (RROKM guess, then continuation in Q, then in S; the same from the pseudoinverse guess where that fails) | {:.0}% | {} | {} |\n\
         | GPU seeds, then continuation in S from the best, then the default chain | {:.0}% | {} | {} |\n\n\
         Where both converged ({}), the seeded solution has the lower P in {} problems and the default in {}.",
        v.problems,
        v.seed,
        v.scorer,
        100.0 * v.default_convergence_rate,
        or_dash(v.default_median_seconds, 2),
        or_dash(v.default_median_iterations, 1),
        100.0 * v.seeded_convergence_rate,
        or_dash(v.seeded_median_seconds, 2),
        or_dash(v.seeded_median_iterations, 1),
        v.both_converged,
        v.seeded_lower_p,
        v.default_lower_p,
    )
    .ok();
}
