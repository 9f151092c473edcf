//! A series group as a protobuf message of its own: the schema (a FileDescriptorSet naming
//! each field, so Foxglove's plots take `/tpik/activations.camera`) and the message bytes.
//!
//! The schema is built with the SDK's `prost_types`; the messages are encoded here, by hand: a
//! timestamp and one `double` per field is ten lines of the wire format, where a reflective
//! encoder (prost-reflect) would be a dependency and a heap map per message.

use foxglove::Encode;
use foxglove::schemas::FrameTransforms;
use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

use super::SeriesGroup;

/// Where Foxglove's schemas take their time from, and the series too.
const TIMESTAMP_FILE: &str = "google/protobuf/timestamp.proto";

/// The FileDescriptorSet of the group's message: `google.protobuf.Timestamp timestamp = 1;`
/// then `double <field> = 2, 3, ...;` in the group's order. The schema name (e.g.
/// "tpik.Activations") is `package.Message`, checked to be so by the caller.
pub(super) fn schema(group: &SeriesGroup) -> Vec<u8> {
    let (package, name) = group
        .schema
        .rsplit_once('.')
        .unwrap_or(("", group.schema.as_str()));
    let timestamp = FrameTransforms::get_schema()
        .and_then(|s| FileDescriptorSet::decode(&*s.data).ok())
        .and_then(|set| {
            set.file
                .into_iter()
                .find(|f| f.name.as_deref() == Some(TIMESTAMP_FILE))
        });
    let field =
        |name: &str, number: i32, kind: Type, type_name: Option<&str>| FieldDescriptorProto {
            name: Some(name.into()),
            number: Some(number),
            label: Some(Label::Optional as i32),
            r#type: Some(kind as i32),
            type_name: type_name.map(Into::into),
            json_name: Some(name.into()),
            ..Default::default()
        };
    let mut fields = vec![field(
        "timestamp",
        1,
        Type::Message,
        Some(".google.protobuf.Timestamp"),
    )];
    for (k, f) in group.fields.iter().enumerate() {
        fields.push(field(f, k as i32 + 2, Type::Double, None));
    }
    let file = FileDescriptorProto {
        name: Some(format!("{}.proto", group.schema.replace('.', "/"))),
        package: (!package.is_empty()).then(|| package.into()),
        dependency: vec![TIMESTAMP_FILE.into()],
        message_type: vec![DescriptorProto {
            name: Some(name.into()),
            field: fields,
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet {
        file: timestamp.into_iter().chain([file]).collect(),
    }
    .encode_to_vec()
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// The message of the group at `nanos` with `values`, one per field, into `out` (cleared).
pub(super) fn encode(nanos: u64, values: &[f64], out: &mut Vec<u8>) {
    out.clear();
    let (sec, nsec) = (nanos / 1_000_000_000, nanos % 1_000_000_000);
    out.push(0x0a); // field 1 (timestamp), length-delimited: at most 17 bytes, one length byte
    out.push(0);
    if sec != 0 {
        out.push(0x08); // its field 1 (seconds), varint
        varint(sec, out);
    }
    if nsec != 0 {
        out.push(0x10); // its field 2 (nanos), varint
        varint(nsec, out);
    }
    out[1] = (out.len() - 2) as u8;
    for (k, v) in values.iter().enumerate() {
        varint(((k as u64 + 2) << 3) | 1, out); // field k + 2, 64-bit
        out.extend_from_slice(&v.to_le_bytes());
    }
}
