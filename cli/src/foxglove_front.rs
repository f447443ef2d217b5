//! The front door of `forkflow foxglove`: the Foxglove WebSocket protocol under both of its
//! names.
//!
//! The protocol (`foxglove/ws-protocol`'s `docs/spec.md`) was published as the WebSocket
//! subprotocol `foxglove.websocket.v1`; the Foxglove SDK's server, which `forkflow foxglove`
//! uses, negotiates the same messages as `foxglove.sdk.v1` (inline schemas in `advertise`) and
//! `foxglove.sdk.v1.1` (a schema table), and answers a client that offers only the old name with
//! HTTP 400. The open clients — the npm `@foxglove/ws-protocol` library, Lichtblick — offer only
//! `foxglove.websocket.v1`.
//!
//! So the server listens on a loopback port of its own and this front listens where the user
//! asked. For each connection it reads the client's opening handshake (RFC 6455 §4.1); if the
//! client offers neither SDK name but does offer `foxglove.websocket.v1`, the front asks the SDK
//! for `foxglove.sdk.v1` and names the chosen subprotocol `foxglove.websocket.v1` in the
//! server's answer (§4.2.2: the server's `Sec-WebSocket-Protocol` must be one the client
//! offered). A client that offers an SDK name gets the SDK's own negotiation, untouched. After
//! the handshake the bytes pass both ways unchanged.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The protocol's published subprotocol name, what the open clients offer.
pub const WEBSOCKET_V1: &str = "foxglove.websocket.v1";
/// The Foxglove SDK's names of the same protocol.
pub const SDK_V1: &str = "foxglove.sdk.v1";
const SDK_V1_1: &str = "foxglove.sdk.v1.1";

/// The longest opening handshake read, bytes (a browser's is well under 2 kB).
pub const MAX_HEAD: usize = 16 * 1024;
/// How long a client may take to send its handshake.
const HEAD_TIMEOUT: Duration = Duration::from_secs(10);

const HEADER: &str = "sec-websocket-protocol";

/// The subprotocols a handshake's head offers, in order, from every `Sec-WebSocket-Protocol`
/// header (the name is case-insensitive; a header may list several, comma-separated).
pub fn offered(head: &str) -> Vec<&str> {
    head.split("\r\n")
        .skip(1)
        .filter_map(|line| line.split_once(':'))
        .filter(|(name, _)| name.trim().eq_ignore_ascii_case(HEADER))
        .flat_map(|(_, value)| value.split(','))
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect()
}

/// The client's handshake as the SDK is to see it, and whether the answer must be renamed: only
/// when the client offers no SDK name and does offer [`WEBSOCKET_V1`] are its
/// `Sec-WebSocket-Protocol` headers replaced by one asking for [`SDK_V1`].
pub fn rewrite_request(head: &str) -> (String, bool) {
    let offers = offered(head);
    let sdk = offers.iter().any(|p| *p == SDK_V1 || *p == SDK_V1_1);
    if sdk || !offers.contains(&WEBSOCKET_V1) {
        return (head.to_string(), false);
    }
    let mut out = String::with_capacity(head.len());
    let mut asked = false;
    for line in head.split_inclusive("\r\n") {
        let is_protocol = line
            .split_once(':')
            .is_some_and(|(name, _)| name.trim().eq_ignore_ascii_case(HEADER));
        if !is_protocol {
            out.push_str(line);
        } else if !asked {
            out.push_str("Sec-WebSocket-Protocol: ");
            out.push_str(SDK_V1);
            out.push_str("\r\n");
            asked = true;
        }
    }
    (out, true)
}

/// The SDK's answer as the client is to see it: its `Sec-WebSocket-Protocol: foxglove.sdk.v1`
/// renamed [`WEBSOCKET_V1`], everything else as it was.
pub fn rewrite_response(head: &str) -> String {
    head.split_inclusive("\r\n")
        .map(|line| match line.split_once(':') {
            Some((name, value))
                if name.trim().eq_ignore_ascii_case(HEADER) && value.trim() == SDK_V1 =>
            {
                format!("{name}: {WEBSOCKET_V1}\r\n")
            }
            _ => line.to_string(),
        })
        .collect()
}

/// Reads from `r` up to the end of an HTTP head (the blank line): (the head, the bytes read
/// after it). Fails on a closed stream, a head longer than [`MAX_HEAD`], or one not in UTF-8.
pub fn read_head(r: &mut impl Read) -> io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            let head = String::from_utf8(buf).map_err(|_| {
                io::Error::new(io::ErrorKind::InvalidData, "the handshake is not UTF-8")
            })?;
            return Ok((head, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("no end of the handshake in {MAX_HEAD} bytes"),
            ));
        }
        let n = r.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The front listener: accepts on the user's address and hands each connection to the SDK's
/// server at `backend`, renaming the subprotocol where the client needs it.
pub struct Front {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
}

impl Front {
    /// Serves `listener`'s connections, relayed to `backend`.
    pub fn start(listener: TcpListener, backend: SocketAddr) -> io::Result<Front> {
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let accept = std::thread::Builder::new()
            .name("foxglove-front".into())
            .spawn(move || {
                for client in listener.incoming() {
                    if flag.load(Ordering::Relaxed) {
                        break;
                    }
                    let Ok(client) = client else { continue };
                    let _ = std::thread::Builder::new()
                        .name("foxglove-conn".into())
                        .spawn(move || {
                            if let Err(e) = relay(client, backend) {
                                eprintln!("foxglove: a client's connection ended: {e}");
                            }
                        });
                }
            })?;
        Ok(Front {
            addr,
            stop,
            accept: Some(accept),
        })
    }

    /// The port the front listens on.
    pub fn port(&self) -> u16 {
        self.addr.port()
    }
}

impl Drop for Front {
    /// Stops accepting (a connection to itself wakes the accept loop); connections already
    /// relayed end with the server.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let mut wake = self.addr;
        if wake.ip().is_unspecified() {
            wake.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
        }
        let _ = TcpStream::connect_timeout(&wake, Duration::from_secs(1));
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

/// One client: its handshake to the SDK (renamed if need be), the SDK's answer back (renamed
/// likewise), then both directions copied until either side closes.
fn relay(mut client: TcpStream, backend: SocketAddr) -> io::Result<()> {
    client.set_read_timeout(Some(HEAD_TIMEOUT))?;
    client.set_nodelay(true)?;
    let (head, rest) = read_head(&mut client)?;
    let (head, renamed) = rewrite_request(&head);
    let mut server = TcpStream::connect(backend)?;
    server.set_nodelay(true)?;
    server.write_all(head.as_bytes())?;
    server.write_all(&rest)?;
    server.set_read_timeout(Some(HEAD_TIMEOUT))?;
    let (answer, rest) = read_head(&mut server)?;
    let answer = if renamed {
        rewrite_response(&answer)
    } else {
        answer
    };
    client.write_all(answer.as_bytes())?;
    client.write_all(&rest)?;
    client.set_read_timeout(None)?;
    server.set_read_timeout(None)?;
    let (mut up_from, mut up_to) = (client.try_clone()?, server.try_clone()?);
    let up = std::thread::Builder::new()
        .name("foxglove-up".into())
        .spawn(move || {
            let _ = io::copy(&mut up_from, &mut up_to);
            let _ = up_to.shutdown(Shutdown::Write);
        })?;
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = server.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 6455 §1.2's sample opening handshake, offering `proto` instead of "chat, superchat".
    fn request(proto: &str) -> String {
        format!(
            "GET /chat HTTP/1.1\r\nHost: server.example.com\r\nUpgrade: websocket\r\n\
             Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
             Origin: http://example.com\r\n{proto}Sec-WebSocket-Version: 13\r\n\r\n"
        )
    }

    #[test]
    fn the_rfc_sample_offers_what_it_lists_across_headers() {
        let head =
            request("Sec-WebSocket-Protocol: chat, superchat\r\nsec-websocket-protocol: x\r\n");
        assert_eq!(offered(&head), ["chat", "superchat", "x"]);
        assert!(offered(&request("")).is_empty());
        // A request line is not a header, whatever it holds.
        assert!(offered("GET /sec-websocket-protocol:a HTTP/1.1\r\n\r\n").is_empty());
    }

    #[test]
    fn an_open_client_is_asked_for_as_the_sdk_and_answered_by_its_own_name() {
        let (head, renamed) = rewrite_request(&request(
            "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n",
        ));
        assert!(renamed);
        assert_eq!(
            head,
            request("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "only the protocol header changes"
        );
        // RFC 6455 §1.3's sample answer, as the SDK gives it.
        let answer = "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n\
                      Connection: Upgrade\r\nSec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n\
                      sec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert_eq!(
            rewrite_response(answer),
            answer.replace(
                "sec-websocket-protocol: foxglove.sdk.v1",
                "sec-websocket-protocol: foxglove.websocket.v1"
            )
        );
    }

    #[test]
    fn an_sdk_client_and_a_stranger_pass_untouched() {
        for proto in [
            "Sec-WebSocket-Protocol: foxglove.sdk.v1.1, foxglove.websocket.v1\r\n",
            "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n",
            "Sec-WebSocket-Protocol: chat\r\n",
            "",
        ] {
            let head = request(proto);
            assert_eq!(rewrite_request(&head), (head.clone(), false), "{proto}");
        }
        // Two headers offering the old name become one asking for the SDK's.
        let (head, renamed) = rewrite_request(&request(
            "Sec-WebSocket-Protocol: chat, foxglove.websocket.v1\r\nSec-WebSocket-Protocol: y\r\n",
        ));
        assert!(renamed);
        assert_eq!(offered(&head), [SDK_V1]);
    }

    #[test]
    fn a_head_is_read_to_its_blank_line_and_what_follows_is_kept() {
        let mut bytes = request("").into_bytes();
        bytes.extend_from_slice(&[0x81, 0x02, b'h', b'i']);
        let (head, rest) = read_head(&mut bytes.as_slice()).unwrap();
        assert_eq!(head, request(""));
        assert_eq!(rest, [0x81, 0x02, b'h', b'i']);
        // Cut short, too long, or not text: an error, never a head.
        let cut = request("");
        let cut = &cut.as_bytes()[..cut.len() - 2];
        assert!(read_head(&mut &cut[..]).is_err());
        let long = vec![b'a'; MAX_HEAD + 4096];
        assert!(read_head(&mut long.as_slice()).is_err());
        assert!(read_head(&mut &b"GET \xff\r\n\r\n"[..]).is_err());
    }
}
