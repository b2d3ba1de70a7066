//! STM32F407 with bxCAN1 (placeholder until the HAL wiring lands).
