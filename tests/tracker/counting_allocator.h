#pragma once
// Linking counting_allocator.cpp into a test binary replaces the global operator new/delete with
// malloc/free versions that count every allocation (a separate translation unit, so GCC does not see
// the malloc/free behind new/delete and warn about a mismatch).
namespace facet::test {
long allocation_count();
}  // namespace facet::test
