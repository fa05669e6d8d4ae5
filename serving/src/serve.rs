//! Serving one taskspace gRPC service: server reflection behind the bearer token.

use crate::security::{RequireToken, Security};
use tonic::service::interceptor::InterceptedService;

/// Server reflection (v1) over the taskspace and health descriptors, behind `security`'s token
/// like every call but health.
pub fn reflection(
    security: &Security,
) -> Result<
    InterceptedService<
        tonic_reflection::server::v1::ServerReflectionServer<
            impl tonic_reflection::server::v1::ServerReflection,
        >,
        RequireToken,
    >,
    tonic_reflection::server::Error,
> {
    let service = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(taskspace_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    Ok(InterceptedService::new(service, security.interceptor()))
}
