//! A fuzz target's runner that can fail when every input is refused (issue 35): shared by the
//! fuzz targets of both crates (`#[path]`-included, as proptest has no such runner).

use proptest::prelude::*;

/// Runs `case` on inputs drawn from `strategy` (`PROPTEST_CASES` of them, else proptest's
/// default), each saying whether its input was accepted (read, not refused); prints how many were
/// and fails when none was: a target whose every input is refused has checked nothing.
pub fn fuzz<S: Strategy>(
    (name, source_file): (&str, &'static str),
    strategy: S,
    case: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) {
    let config = ProptestConfig { source_file: Some(source_file), ..ProptestConfig::default() };
    let (tried, accepted) = (std::cell::Cell::new(0u32), std::cell::Cell::new(0u32));
    let mut runner = proptest::test_runner::TestRunner::new(config);
    let result = runner.run(&strategy, |input| {
        tried.set(tried.get() + 1);
        if case(input)? {
            accepted.set(accepted.get() + 1);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    // Replayed regressions come on top of the configured cases.
    eprintln!("{name}: {} of {} inputs accepted", accepted.get(), tried.get());
    assert!(accepted.get() > 0, "{name}: every input was refused, so nothing was checked");
}
