//! The `pulso` binary: thin subcommands over the library (`serve` is the default).

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};

/// mimalloc: the server allocates many small short-lived buffers per request (JSON in and
/// out); glibc malloc cost ~14 % of the CPU of a c2d request in profiles. Through
/// [`pulso::alloc::Allocator`]: plain blocks whenever word alignment suffices.
#[global_allocator]
static GLOBAL: pulso::alloc::Allocator = pulso::alloc::Allocator;
use pulso::cli::run_batch;
use pulso::config::{LimitArgs, ServeArgs};

#[derive(Parser)]
#[command(
    name = "pulso",
    version,
    about = "Analysis of sampled-data control systems",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// With no subcommand: serve.
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Serve HTTP/JSON and gRPC (the default).
    Serve(Box<ServeArgs>),
    /// NDJSON requests in (stdin or --input), NDJSON results out (stdout or --output), offline.
    Batch {
        /// Input file (default: standard input).
        #[arg(long)]
        input: Option<PathBuf>,
        /// Output file (default: standard output).
        #[arg(long)]
        output: Option<PathBuf>,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Assignments: check a file, a student's sheet and key, grade a class.
    Assignment {
        /// What to do.
        #[command(subcommand)]
        command: pulso::assignment::cli::AssignmentCommand,
    },
    /// Print a new random API key and its keys-file line (`LABEL:sha256`); the key is shown
    /// once, the file stores only its hash.
    NewKey {
        /// The key's label (names the caller in logs, metrics and job ownership).
        label: String,
    },
    /// Exit 0 when the service's /healthz answers 200 (for container HEALTHCHECK).
    Healthcheck {
        /// URL to probe (default: http://$PULSO_HTTP_ADDR/healthz, 0.0.0.0 read as 127.0.0.1).
        #[arg(long)]
        url: Option<String>,
        /// Timeout in seconds.
        #[arg(long, default_value_t = 3)]
        timeout: u64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Serve(args)) => serve(*args),
        None => serve(cli.serve),
        Some(Command::Batch {
            input,
            output,
            limits,
        }) => batch(input, output, limits),
        Some(Command::Healthcheck { url, timeout }) => healthcheck(url, timeout),
        Some(Command::NewKey { label }) => new_key(&label),
        Some(Command::Assignment { command }) => pulso::assignment::cli::run(command),
    }
}

fn new_key(label: &str) -> ExitCode {
    let key = pulso::access::new_key();
    let line = format!("{label}:{}", pulso::access::hash_key(&key));
    if let Err(e) = pulso::access::ApiKeys::parse(&line) {
        eprintln!("pulso new-key: {e}");
        return ExitCode::from(2);
    }
    println!("key (give it to the client; it is not stored): {key}");
    println!("keys-file line (append it to PULSO_API_KEYS_FILE): {line}");
    ExitCode::SUCCESS
}

fn serve(args: ServeArgs) -> ExitCode {
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    if args.io_threads > 0 {
        builder.worker_threads(args.io_threads);
    }
    let rt = match builder.enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("pulso: cannot start the runtime: {e}");
            return ExitCode::from(1);
        }
    };
    let result = rt.block_on(async {
        let _tracing = pulso::telemetry::init_tracing(args.log_format);
        pulso::server::run(&args).await
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pulso: {e}");
            ExitCode::from(1)
        }
    }
}

fn batch(input: Option<PathBuf>, output: Option<PathBuf>, limits: LimitArgs) -> ExitCode {
    let limits = limits.limits();
    pulso::cli::widen_pipes();
    let reader: Box<dyn io::BufRead> = match input {
        Some(p) => match File::open(&p) {
            Ok(f) => Box::new(BufReader::new(f)),
            Err(e) => {
                eprintln!("pulso batch: cannot open {}: {e}", p.display());
                return ExitCode::from(1);
            }
        },
        None => Box::new(BufReader::new(io::stdin().lock())),
    };
    let writer: Box<dyn io::Write + Send> = match output {
        Some(p) => match File::create(&p) {
            Ok(f) => Box::new(BufWriter::new(f)),
            Err(e) => {
                eprintln!("pulso batch: cannot create {}: {e}", p.display());
                return ExitCode::from(1);
            }
        },
        None => Box::new(BufWriter::new(stdout_file())),
    };
    match run_batch(reader, writer, &limits) {
        Ok(s) => {
            eprintln!(
                "pulso batch: {} items, {} failed, {:.3} s, {:.0} items/s",
                s.items,
                s.failed,
                s.seconds,
                s.rate()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pulso batch: {e}");
            ExitCode::from(1)
        }
    }
}

/// Standard output as a plain file (a duplicate of descriptor 1), or `io::stdout()` when
/// it cannot be duplicated. `Stdout` is line buffered: every write of a result block
/// searched it for its last newline (`memrchr` over a step result's 37 KB was 1.5 % of a
/// step item in `pulso batch`), although blocks of whole lines are written anyway.
#[cfg(unix)]
fn stdout_file() -> Box<dyn Write + Send> {
    use std::os::fd::AsFd;
    match io::stdout().as_fd().try_clone_to_owned() {
        Ok(fd) => Box::new(File::from(fd)),
        Err(_) => Box::new(io::stdout()),
    }
}

#[cfg(not(unix))]
fn stdout_file() -> Box<dyn Write + Send> {
    Box::new(io::stdout())
}

/// A minimal HTTP/1.1 GET (slim images have no curl).
fn healthcheck(url: Option<String>, timeout: u64) -> ExitCode {
    let url = url.unwrap_or_else(|| {
        let addr = std::env::var("PULSO_HTTP_ADDR").unwrap_or_else(|_| "127.0.0.1:8080".into());
        let addr = addr
            .replace("0.0.0.0", "127.0.0.1")
            .replace("[::]", "[::1]");
        format!("http://{addr}/healthz")
    });
    let Some(rest) = url.strip_prefix("http://") else {
        eprintln!("pulso healthcheck: only http:// URLs are supported");
        return ExitCode::from(2);
    };
    let (hostport, path) = match rest.find('/') {
        Some(i) => (&rest[..i], &rest[i..]),
        None => (rest, "/"),
    };
    let t = Duration::from_secs(timeout.max(1));
    let addr: Option<SocketAddr> = hostport.to_socket_addrs().ok().and_then(|mut a| a.next());
    let Some(addr) = addr else {
        eprintln!("pulso healthcheck: cannot resolve {hostport}");
        return ExitCode::from(1);
    };
    let result = (|| -> io::Result<String> {
        let mut s = TcpStream::connect_timeout(&addr, t)?;
        s.set_read_timeout(Some(t))?;
        s.set_write_timeout(Some(t))?;
        write!(
            s,
            "GET {path} HTTP/1.1\r\nHost: {hostport}\r\nConnection: close\r\n\r\n"
        )?;
        let mut buf = Vec::new();
        s.take(4096).read_to_end(&mut buf)?;
        Ok(String::from_utf8_lossy(&buf).into_owned())
    })();
    match result {
        Ok(resp) if resp.starts_with("HTTP/1.1 200") || resp.starts_with("HTTP/1.0 200") => {
            ExitCode::SUCCESS
        }
        Ok(resp) => {
            eprintln!(
                "pulso healthcheck: {}",
                resp.lines().next().unwrap_or("no status line")
            );
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("pulso healthcheck: {url}: {e}");
            ExitCode::from(1)
        }
    }
}
