//! MCAP records parsed only after their length-prefixed fields are checked to fit.
//!
//! mcap's parser reserves memory for a string map or a byte field from the length the bytes
//! claim, before it knows the record holds that much: one flipped length byte in a metadata
//! record asked for gigabytes and aborted the reader. Every field's length is checked here
//! against the record's own size first, so a damaged record is an error, never an abort.

use mcap::records::{Record, op};

use crate::{Error, Result};

/// Parses a record body whose fields fit inside it.
pub(super) fn parse(opcode: u8, body: &[u8]) -> Result<Record<'_>> {
    if !fields_fit(opcode, body) {
        return Err(Error::CorruptRecord {
            opcode,
            len: body.len() as u64,
        });
    }
    Ok(mcap::parse_record(opcode, body)?)
}

struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn skip(&mut self, n: u64) -> Option<()> {
        let n = usize::try_from(n).ok()?;
        self.0 = self.0.get(n..)?;
        Some(())
    }
    fn int(&mut self, width: usize) -> Option<u64> {
        let b = self.0.get(..width)?;
        let mut v = [0u8; 8];
        v[..width].copy_from_slice(b);
        self.0 = &self.0[width..];
        Some(u64::from_le_bytes(v))
    }
    /// A u32-prefixed string or byte array.
    fn prefixed32(&mut self) -> Option<()> {
        let n = self.int(4)?;
        self.skip(n)
    }
    /// A string map: its byte length, then that many bytes of prefixed key-value pairs.
    fn map(&mut self) -> Option<()> {
        let n = usize::try_from(self.int(4)?).ok()?;
        let mut inner = Fields(self.0.get(..n)?);
        while !inner.0.is_empty() {
            inner.prefixed32()?;
            inner.prefixed32()?;
        }
        self.0 = &self.0[n..];
        Some(())
    }
}

fn fields_fit(opcode: u8, body: &[u8]) -> bool {
    let mut f = Fields(body);
    let ok = match opcode {
        op::SCHEMA => (|| {
            f.int(2)?;
            f.prefixed32()?;
            f.prefixed32()?;
            f.prefixed32()
        })(),
        op::CHANNEL => (|| {
            f.int(2)?;
            f.int(2)?;
            f.prefixed32()?;
            f.prefixed32()?;
            f.map()
        })(),
        op::METADATA => (|| {
            f.prefixed32()?;
            f.map()
        })(),
        op::ATTACHMENT => (|| {
            f.int(8)?;
            f.int(8)?;
            f.prefixed32()?;
            f.prefixed32()?;
            let n = f.int(8)?;
            f.skip(n)?;
            f.int(4).map(|_| ())
        })(),
        op::CHUNK => (|| {
            f.int(8)?;
            f.int(8)?;
            f.int(8)?;
            f.int(4)?;
            f.prefixed32()?;
            let n = f.int(8)?;
            f.skip(n)
        })(),
        op::MESSAGE_INDEX => (|| {
            f.int(2)?;
            f.prefixed32()
        })(),
        _ => Some(()),
    };
    ok.is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_metadata_record_with_a_huge_length_is_refused_not_allocated() {
        // name "a", then a map claiming 4 GiB of entries.
        let mut body = vec![1, 0, 0, 0, b'a'];
        body.extend(u32::MAX.to_le_bytes());
        assert!(parse(op::METADATA, &body).is_err());
        // An entry whose key claims more than the map holds.
        let mut body = vec![1, 0, 0, 0, b'a', 8, 0, 0, 0];
        body.extend(0x7fff_ffffu32.to_le_bytes());
        body.extend([0, 0, 0, 0]);
        assert!(parse(op::METADATA, &body).is_err());
        // A well-formed one parses.
        let mut body = vec![1, 0, 0, 0, b'a', 10, 0, 0, 0];
        body.extend([1, 0, 0, 0, b'k', 1, 0, 0, 0, b'v']);
        assert!(matches!(
            parse(op::METADATA, &body),
            Ok(Record::Metadata(_))
        ));
    }
}
