//! The long HTTP fuzz run: `cargo bench --bench http_fuzz -- --inputs 100000 --seed N`
//! (`--only INDEX` reruns one input). Prints inputs/s, the status histograms and every oracle
//! violation (see `tests/fuzz_support/mod.rs`); exits 1 on a violation, 2 on a bad argument.

#[path = "../tests/fuzz_support/mod.rs"]
mod fuzz_support;

fn main() {
    let mut opts = fuzz_support::Options {
        inputs: 100_000,
        seed: 1,
        only: None,
        progress_every: 10_000,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |name: &str| -> u64 {
            match args.next().map(|v| v.parse::<u64>()) {
                Some(Ok(v)) => v,
                _ => {
                    eprintln!("{name} needs an unsigned integer");
                    std::process::exit(2);
                }
            }
        };
        match a.as_str() {
            "--inputs" => opts.inputs = num("--inputs"),
            "--seed" => opts.seed = num("--seed"),
            "--only" => opts.only = Some(num("--only")),
            // cargo bench passes `--bench`; ignore it.
            "--bench" => {}
            other => {
                eprintln!("unknown argument {other:?} (use --inputs N --seed N [--only INDEX])");
                std::process::exit(2);
            }
        }
    }
    match fuzz_support::run(&opts) {
        Ok(rep) => {
            println!("{}", rep.summary());
            if rep.violation_count > 0 {
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("seed {}: {e}", opts.seed);
            std::process::exit(1);
        }
    }
}
