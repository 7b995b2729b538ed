//! The viewer pointed at something that is not a relay (a real sshd, a web
//! server, a silent port) or given a wrong token: it says so in words and
//! what to do, quickly, instead of retrying for ever or quoting bytes.

use sparsecast_tests::ssh::SshServer;
use sparsecast_tests::{bin, Job, JobSpec, Scratch};
use std::io::{Read, Write};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn headless(address: &str, token: &str, scratch: &Scratch) -> (Output, Duration) {
    let started = Instant::now();
    let output = Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(bin("viewer"))
        .args([
            "--headless",
            "--connect",
            address,
            "--token",
            token,
            "--timeout",
            "20",
            "-o",
        ])
        .arg(scratch.path("never.png"))
        .output()
        .unwrap();
    (output, started.elapsed())
}

fn refused_in_words(output: &Output, elapsed: Duration, words: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains(words), "{words:?} not in {stderr}");
    assert!(elapsed < Duration::from_secs(10), "{elapsed:?}: {stderr}");
}

#[test]
fn an_sshd_is_named_as_one() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let (output, elapsed) = headless(&format!("127.0.0.1:{}", server.port), "t", &scratch);
    refused_in_words(&output, elapsed, "is an SSH server");
    refused_in_words(&output, elapsed, "not a sparsecast relay");
}

/// A server that answers every connection with `answer` and closes.
fn answering(answer: &'static [u8]) -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let mut stream = stream;
            let mut request = [0u8; 256];
            let _ = stream.set_read_timeout(Some(Duration::from_millis(200)));
            let _ = stream.read(&mut request);
            let _ = stream.write_all(answer);
        }
    });
    address
}

#[test]
fn a_web_server_is_named_as_one_and_a_silent_port_is_questioned() {
    let scratch = Scratch::new();
    let web = answering(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n");
    let (output, elapsed) = headless(&web, "t", &scratch);
    refused_in_words(
        &output,
        elapsed,
        "is an HTTP server (it says \"HTTP/1.1 400 Bad Request\")",
    );

    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = silent.local_addr().unwrap().to_string();
    let (output, _) = headless(&address, "t", &scratch);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("is this the relay's address"), "{stderr}");
    drop(silent);
}

#[test]
fn a_wrong_token_says_where_the_token_is_and_is_not_retried() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let job = Job::start(&JobSpec::default()).unwrap();
    let scratch = Scratch::new();
    let (output, elapsed) = headless(&job.address, "not-the-token", &scratch);
    refused_in_words(&output, elapsed, "wrong token: check the token");
    refused_in_words(&output, elapsed, "--token-file");
    // One try only.
    std::thread::sleep(Duration::from_millis(300));
    let log = job.stdout() + &job.stderr();
    assert_eq!(
        log.matches("closing connection: wrong token").count(),
        1,
        "{log}"
    );
}
