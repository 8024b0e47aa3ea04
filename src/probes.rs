//! Probes (placeholder).
