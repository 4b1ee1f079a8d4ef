//! The GPU evaluator shared by a test binary, with the skip/require policy of CI.

use dexplore::batch::{GpuEvaluator, Precision};
use std::sync::OnceLock;

/// The shared f32 GPU evaluator, or `None` (with a loud message) when no adapter exists and
/// `DEXPLORE_REQUIRE_GPU` is unset. With `DEXPLORE_REQUIRE_GPU=1` a missing adapter fails the test.
pub fn gpu() -> Option<&'static GpuEvaluator> {
    static GPU: OnceLock<Result<GpuEvaluator, String>> = OnceLock::new();
    match GPU.get_or_init(|| GpuEvaluator::new(Precision::F32).map_err(|e| e.to_string())) {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("DEXPLORE_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("DEXPLORE_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!(
                "\n!!!!!!!! SKIPPING GPU TEST: no GPU adapter ({e}); set DEXPLORE_REQUIRE_GPU=1 to fail instead !!!!!!!!\n"
            );
            None
        }
    }
}
