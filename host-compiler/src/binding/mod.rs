//! Binding files (TOML) and DBC signal definitions.
