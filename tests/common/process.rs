//! Child processes of the binary, watched through their stderr.

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStderr, Command, Stdio};

/// Spawn `c` with stderr piped, read it until a line contains `until`, then send `sig`
/// (none: leave it running); returns the child and the text read so far.
pub fn spawn_until(
    mut c: Command,
    until: &str,
    sig: Option<i32>,
) -> (Child, BufReader<ChildStderr>, String) {
    let mut child = c
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut text = String::new();
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 {
        text.push_str(&line);
        if line.contains(until) {
            if let Some(s) = sig {
                // SAFETY: kill(2) on our own child's pid.
                unsafe {
                    libc::kill(child.id() as libc::pid_t, s);
                }
            }
            return (child, err, text);
        }
        line.clear();
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("never saw '{until}': {text}");
}

/// The rest of a child's stderr and its exit code.
pub fn finish(
    mut child: Child,
    mut err: BufReader<ChildStderr>,
    mut text: String,
) -> (Option<i32>, String) {
    let mut rest = String::new();
    let _ = std::io::Read::read_to_string(&mut err, &mut rest);
    text.push_str(&rest);
    (child.wait().unwrap().code(), text)
}
