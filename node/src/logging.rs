//! Logging set-up shared by the binaries: `tracing` to stderr, filtered by `RUST_LOG` (else the
//! binary's default), with colour only on a terminal and never when `NO_COLOR` is set
//! (no-color.org), so log files and journald get plain text.

/// Installs the subscriber; `default_filter` applies when `RUST_LOG` is unset or invalid.
pub fn init(default_filter: &str) {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| default_filter.into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(use_colour(std::io::IsTerminal::is_terminal(&std::io::stderr()), std::env::var_os("NO_COLOR")))
        .init();
}

/// Colour on a terminal unless `NO_COLOR` is set to anything non-empty.
fn use_colour(terminal: bool, no_color: Option<std::ffi::OsString>) -> bool {
    terminal && no_color.is_none_or(|v| v.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(use_colour(true, None));
        assert!(!use_colour(false, None));
        assert!(!use_colour(true, Some("1".into())));
        assert!(use_colour(true, Some("".into())));
    }
}
