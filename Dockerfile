# Tait: `docker build -t tait .`, then either a token made once in the data volume
#   docker run --rm -v tait-data:/data tait tait token create --data /data --name me --admin
#   docker run -p 8080:8080 -v tait-data:/data tait
# or an admin token given at start (stored hashed):
#   docker run -p 8080:8080 -v tait-data:/data -e TAIT_ADMIN_TOKEN="$(openssl rand -hex 32)" tait
# The server listens on 0.0.0.0 in the container, so it refuses to start without a token
# (or TAIT_INSECURE=true). The API is then at http://localhost:8080 (see README, api/README.md).
# `.git` is not copied in, so results name their commit "unknown" unless it is passed:
#   docker build --build-arg TAIT_GIT_COMMIT="$(git rev-parse HEAD)" -t tait .

# ---- build ----
FROM rust:1-slim-bookworm AS builder
WORKDIR /src
# Dependencies first, so editing the sources does not rebuild them.
COPY Cargo.toml Cargo.lock ./
# The code-generation flags (x86-64-v3), so the dependencies are built as the sources will be.
COPY .cargo .cargo
RUN mkdir -p src && echo 'fn main() {}' > src/main.rs && touch src/lib.rs \
    && cargo build --release --locked --bin tait || true
COPY . .
# Read by build.rs (empty: "unknown").
ARG TAIT_GIT_COMMIT=""
# Make sure cargo sees the real sources as newer than the stub build.
RUN touch src/main.rs src/lib.rs \
    && cargo build --release --locked --bin tait \
    && strip target/release/tait

# ---- run ----
FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates curl \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin tait \
    && mkdir -p /data && chown tait:tait /data
COPY --from=builder /src/target/release/tait /usr/local/bin/tait
USER tait
ENV TAIT_ADDR=0.0.0.0:8080 \
    TAIT_DATA=/data \
    RUST_LOG=info
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=5s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
# SIGTERM (docker stop) shuts down gracefully within 10 s (docker's default grace): running jobs
# are queued again for the next start, every stream client gets `end`.
STOPSIGNAL SIGTERM
CMD ["tait", "serve", "--addr", "0.0.0.0:8080", "--data", "/data"]
