/* Memory map of QEMU's mps2-an500 (ARM MPS2 FPGA image AN500, Cortex-M7):
   ZBT SSRAM1 (4 MB at 0x00000000) holds code and constants ("flash"; on a
   part such as an STM32H7 this is the internal flash), ZBT SSRAM2/3 (4 MB at
   0x20000000) holds data, bss and the stack ("RAM"). No heap section: nothing
   may allocate (see allocator.cpp). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_SIZE = DEFINED(STACK_SIZE) ? STACK_SIZE : 0x8000;  /* 32 kB */

ENTRY(mic_reset_handler)

SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > FLASH
  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH
  .init_array :
  {
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > FLASH

  .data :
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(8);
    __data_end = .;
  } > RAM AT > FLASH
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    __bss_start = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(8);
    __bss_end = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    __stack_limit = .;
    . += STACK_SIZE;
    __stack_top = .;
  } > RAM

  /DISCARD/ : { *(.ARM.attributes.discard) }
}
