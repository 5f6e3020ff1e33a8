//! One module per subcommand.

pub mod audit;
pub mod bench;
pub mod certs;
pub mod compare;
pub mod eval;
pub mod frames;
pub mod grid;
pub mod model;
pub mod report;
pub mod run;
pub mod scale;
pub mod train;
