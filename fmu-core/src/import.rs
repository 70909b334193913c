//! (importer: next)
