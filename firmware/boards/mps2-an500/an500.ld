/* Linker script of the lwrctl board image for the Arm MPS2 AN500 FPGA image (Cortex-M7,
 * FPv5-D16), as QEMU's mps2-an500 models it:
 *   0x00000000 .. 0x003fffff  ZBT SSRAM1, 4 MiB: vector table, code, constants (the
 *                             "flash" of this image; a real part has its flash here)
 *   0x20000000 .. 0x203fffff  ZBT SSRAM2/3, 4 MiB: .data, .bss, stack
 * No heap: there is no heap section and no `end`/_sbrk, so anything that pulls in malloc
 * (or newlib's stdio, or the C++ exception runtime, which allocates) fails to link. */
ENTRY(lwrctl_reset)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_SIZE = 64K;

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  /* The recorded inputs of the fixed-input run (test data, not firmware): their own
   * section so that the footprint figures can leave them out. */
  .recorded :
  {
    . = ALIGN(8);
    *(.lwrctl_recorded .lwrctl_recorded.*)
  } > FLASH

  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > FLASH

  .init_array :
  {
    . = ALIGN(4);
    __preinit_array_start = .;
    KEEP(*(.preinit_array))
    __preinit_array_end = .;
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > FLASH

  .data :
  {
    . = ALIGN(8);
    _sdata = .;
    *(.data .data.*)
    . = ALIGN(8);
    _edata = .;
  } > RAM AT > FLASH
  _sidata = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    . = ALIGN(8);
    _sbss = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(8);
    _ebss = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    _stack_bottom = .;
    . = . + STACK_SIZE;
    _stack_top = .;
  } > RAM

  /DISCARD/ : { *(.fini_array*) *(.comment) }
}
