//! Raw-bytes DDS readers and writers, for services whose payload layout depends on the client's
//! RMW (see `docs/decisions/0002-parameter-services-both-styles.md`).

use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier;

/// A received sample as bytes: the body after the 4-byte encapsulation header, and its byte order.
#[derive(Debug, Clone)]
pub struct RawSample {
    pub body: Vec<u8>,
    pub little_endian: bool,
}

#[derive(Debug, thiserror::Error)]
#[error("raw sample: {0}")]
pub struct RawError(String);

pub struct RawAdapter;

const ENCODINGS: [RepresentationIdentifier; 2] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
];

impl DeserializerAdapter<RawSample> for RawAdapter {
    type Error = RawError;
    type Decoded = RawSample;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ENCODINGS
    }
    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawSample> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawSample, RawError> {
        Ok(RawSample {
            body: input.to_vec(),
            little_endian: encoding != RepresentationIdentifier::CDR_BE,
        })
    }
}

impl DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// Body bytes to send, little-endian plain CDR (the writer adds the encapsulation header).
#[derive(Debug, Clone)]
pub struct RawBody(pub Vec<u8>);

impl SerializerAdapter<RawBody> for RawAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawBody) -> Result<rustdds::bytes::Bytes, RawError> {
        Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0))
    }
}
