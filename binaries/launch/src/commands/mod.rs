//! One module per subcommand.

pub mod audit;
pub mod bench;
pub mod eval;
pub mod model;
pub mod report;
pub mod run;
pub mod train;
