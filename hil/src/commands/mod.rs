pub mod bench;
pub mod compare;
pub mod run;
pub mod soak;
