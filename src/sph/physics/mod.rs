//! Physics terms, one file per term, each citing the paper and equation it implements.

pub mod cleary1999_conduction;
