//! The integration test binary: one crate, topic modules (see each module's header).

mod it;
