//! Placeholder crate: see ARCHITECTURE.md for what this crate will hold and which issue fills it.
