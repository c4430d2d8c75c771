fn main() -> std::process::ExitCode {
    // A build for x86-64-v3 (.cargo/config.toml) would die of an illegal instruction on an older
    // CPU somewhere in the numerics; say so at once instead.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    if !(std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"))
    {
        eprintln!(
            "tait: this binary was built for x86-64-v3 (AVX2, FMA) and this CPU lacks them; \
             rebuild with RUSTFLAGS=\"-C target-cpu=x86-64\" cargo build --release"
        );
        return std::process::ExitCode::from(2);
    }
    tait::cli::main()
}
