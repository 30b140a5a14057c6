//! The firmware's wheel command line (REFERENCE §4), sans-IO: `%04d,%04d\n`
//! (left, right), e.g. `0120,-085\n`; the firmware answers with its applied
//! values in the same form.

use crate::drive::WheelCommand;
use thiserror::Error;

/// Why a robot's answer could not be read.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum CommandError {
    /// Not `<int>,<int>` followed by a newline.
    #[error("not a `left,right` line: {0:?}")]
    Malformed(String),
}

/// Encodes a command as the firmware reads it: `%04d,%04d\n`.
pub fn encode(cmd: WheelCommand) -> String {
    format!("{:04},{:04}\n", cmd.left, cmd.right)
}

/// Decodes one `left,right` line (an answer, or a command in the simulated
/// firmware). Leading zeros, a sign, and a trailing `\r\n` or `\n` are
/// accepted; anything else is an error.
pub fn decode(bytes: &[u8]) -> Result<WheelCommand, CommandError> {
    let bad = || {
        CommandError::Malformed(String::from_utf8_lossy(&bytes[..bytes.len().min(32)]).into_owned())
    };
    let text = std::str::from_utf8(bytes).map_err(|_| bad())?;
    let line = text.strip_suffix('\n').ok_or_else(bad)?;
    let line = line.strip_suffix('\r').unwrap_or(line);
    let (l, r) = line.split_once(',').ok_or_else(bad)?;
    let num = |s: &str| -> Result<i32, CommandError> {
        if s.is_empty()
            || s.len() > 6
            || !s
                .trim_start_matches(['-', '+'])
                .bytes()
                .all(|c| c.is_ascii_digit())
        {
            return Err(bad());
        }
        s.parse().map_err(|_| bad())
    };
    Ok(WheelCommand {
        left: num(l)?,
        right: num(r)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_firmware_format() {
        assert_eq!(
            encode(WheelCommand {
                left: 120,
                right: -85
            }),
            "0120,-085\n"
        );
        assert_eq!(encode(WheelCommand::STOP), "0000,0000\n");
        assert_eq!(
            encode(WheelCommand {
                left: -250,
                right: 250
            }),
            "-250,0250\n"
        );
        for l in [-250, -85, -1, 0, 7, 65, 250] {
            for r in [-250, -3, 0, 99, 250] {
                let c = WheelCommand { left: l, right: r };
                let line = encode(c);
                assert_eq!(line.len(), 10, "{line:?}"); // 9 bytes + newline... 4+1+4+1
                assert_eq!(decode(line.as_bytes()), Ok(c));
            }
        }
        assert_eq!(decode(b"0,0\r\n"), Ok(WheelCommand::STOP));
        for bad in [
            &b"0120,-085"[..],
            b"",
            b"abc\n",
            b"1,2,3\n",
            b",5\n",
            b"12345678,1\n",
            b"\xff,1\n",
            b"1 ,2\n",
        ] {
            assert!(decode(bad).is_err(), "{bad:?}");
        }
    }
}
